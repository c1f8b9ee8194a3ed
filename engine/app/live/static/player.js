// Playback of a recorded run (`blockrun view`): the recording stands in for the server. It makes
// the same hello, frame and status messages as a live flight, so the rest of the page is the
// same, and takes the same control messages (pause, resume, step, reset = rewind, speed).
//
// A recording: {diagram, t: [s...], record: [{name, unit}], columns: {name: [...]},
// quadcopters: [{path, lx, ly}], quad_columns: {path: {position: [3 names], angles: [3 names],
// omega: [4 names] | null}}, setpoint, charts}.

export class Player {
  constructor(rec, emit) {
    this.rec = rec;
    this.emit = emit;             // (message) => void, as if it came from the server
    this.t = rec.t.length ? rec.t[0] : 0;
    this.i = 0;
    this.speed = 1;
    this.playing = true;          // a recording plays when it is opened
    this.lastWall = null;
    this.flight = 1;              // a rewind starts a new 'flight' (the page clears the trail)
  }

  get tEnd() { return this.rec.t.length ? this.rec.t[this.rec.t.length - 1] : 0; }

  start() {
    const r = this.rec;
    this.emit({
      type: 'hello', protocol: 1, role: 'watch', mode: 'view', diagram: r.diagram, dt: null, t_end: this.tEnd,
      speed: this.speed, frame_hz: null, record: r.record, inputs: [], quadcopters: r.quadcopters,
      setpoint: r.setpoint || {}, charts: r.charts, params: {}, failsafe_s: null,
    });
    this._status('playing');
    this._frame();
  }

  /** 'playing', 'paused' or 'ended' (a recording is never 'running': nothing is simulated). */
  state() { return this.playing ? 'playing' : (this.i >= this.rec.t.length - 1 ? 'ended' : 'paused'); }

  _status(message) {
    this.emit({ type: 'status', state: this.state(), speed: this.speed, flight: this.flight, fault: null, message });
  }

  /** The sample at or before `t` (binary search). */
  _index(t) {
    const ts = this.rec.t;
    let lo = 0, hi = ts.length - 1;
    if (hi < 0) return 0;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (ts[mid] <= t) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  _frame() {
    const r = this.rec, i = this.i;
    const values = {};
    for (const { name } of r.record) values[name] = r.columns[name] ? r.columns[name][i] : null;
    const quads = {};
    for (const [path, c] of Object.entries(r.quad_columns || {})) {
      quads[path] = {
        position: c.position.map((n) => values[n]),
        angles: c.angles.map((n) => values[n]),
        omega: c.omega ? c.omega.map((n) => values[n]) : [0, 0, 0, 0],
      };
    }
    this.emit({ type: 'frame', t: r.t[i], k: i, state: this.state(), rtf: this.playing ? this.speed : 0,
      behind: false, values, quads, inputs: {} });
  }

  /** Advance with the wall clock (called once per animation frame). */
  tick(nowMs) {
    const dt = this.lastWall === null ? 0 : (nowMs - this.lastWall) / 1000;
    this.lastWall = nowMs;
    if (!this.playing || !this.rec.t.length) return;
    this.t = Math.min(this.tEnd, this.t + dt * this.speed);
    const i = this._index(this.t);
    if (i !== this.i) { this.i = i; this._frame(); }
    if (this.t >= this.tEnd) { this.playing = false; this._status('the end of the recording'); this._frame(); }
  }

  /** Jump to time `t` (the slider). */
  seek(t) {
    this.t = Math.max(0, Math.min(this.tEnd, t));
    this.i = this._index(this.t);
    this._frame();
  }

  /** The control messages of the live protocol. */
  handle(msg) {
    if (msg.type === 'speed') { this.speed = msg.value; this._status(`speed ${msg.value}`); return; }
    if (msg.type !== 'control') return;
    if (msg.action === 'pause') { this.playing = false; this._status('paused'); this._frame(); }
    else if (msg.action === 'resume') {
      if (this.t >= this.tEnd) this.seek(this.rec.t[0] || 0);      // play again from the start
      this.playing = true; this._status('playing');
    } else if (msg.action === 'step') {
      this.playing = false;
      this.i = Math.min(this.rec.t.length - 1, this.i + 1);
      this.t = this.rec.t[this.i];
      this._frame();
      this._status('paused');
    } else if (msg.action === 'reset') {
      this.seek(this.rec.t[0] || 0);
      this.flight += 1;
      this._status('rewound');
    }
  }
}
