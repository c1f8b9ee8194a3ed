// The live page of `blockrun fly`: one WebSocket (protocol 1, docs/live.md), the virtual remote
// controller, the 3D view, the strip charts and the HUD.
//
// Test hooks (stable): window.blockrun.connected is true while the socket is open;
// window.blockrun.latest is the last frame received ({t, values: {record name: number}, ...});
// window.blockrun.hello / .status are the last hello and status frames;
// window.blockrun.metrics has the measured stick-to-frame latencies (ms) and the frame rates.

import { Stick, Keys } from './sticks.js';
import { Gamepads, escapeHtml } from './gamepad.js';
import { Hud } from './hud.js';
import { Charts } from './charts.js';

const $ = (id) => document.getElementById(id);
const KEEPALIVE_HZ = 30;          // the page polls keys and gamepad at this rate (link.js sends)
const HUD_HZ = 10;
// Inports take the stick axes in this order, component after component (a lone scalar such as
// a throttle goes on the left stick's vertical, as on a mode-2 transmitter).
const INPORT_AXES = [[0, 1], [0, 0], [1, 1], [1, 0]];   // [stick, axis]: left y, left x, right y, right x
const AXIS_NAMES = ['left ↕', 'left ↔', 'right ↕', 'right ↔'];

const api = (window.blockrun = {
  connected: false, latest: null, hello: null, status: null, errors: [],
  metrics: { latencies: [], fps: 0, framesPerSecond: 0 },
  messageSeconds: 4,   // how long a passing message stays (server errors: 2.5 times as long)
  message: null,       // the last passing message: { text, cleared }
});

let hello = null;
let role = 'watch';
let scene = null;
let charts = null;
let status = { state: '-', speed: 1, flight: null, fault: null };
let frameCount = 0, renderCount = 0;
let probe = null;                 // {t0, expect: {input: value}}: a stick change awaiting its frame
let effective = [[0, 0], [0, 0]]; // the sticks in effect (pointer, keys or gamepad)
let speedMps = NaN, prevQuad = null;

const hud = new Hud($('hud'), $('fault'));
const gamepads = new Gamepads();
const sticks = [
  new Stick($('stick-left'), (v, e) => refreshSticks(e)),
  new Stick($('stick-right'), (v, e) => refreshSticks(e)),
];
const keys = new Keys(() => refreshSticks(null), command);

// ---- the link (a worker owns the WebSocket: link.js) ------------------------------------------

function wsUrl() {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const token = new URLSearchParams(location.search).get('token');
  return `${proto}//${location.host}/ws${token ? `?token=${encodeURIComponent(token)}` : ''}`;
}

// Where the messages come from: the live server through the link, or a recording played in the
// page (`blockrun view`: a recording inlined by --html, or served as recording.json).
const VIEW = window.BLOCKRUN_RECORDING ? 'file' : (document.body.dataset.mode === 'view' ? 'view' : null);
let link = null;
let player = null;

function dispatch(d) {
  if (d.type === 'frame') onFrame(d);
  else if (d.type === 'hello') onHello(d);
  else if (d.type === 'status') onStatus(d);
  else if (d.type === 'error') onError(d);
}

function startLink() {
  link = new Worker(new URL('./link.js', import.meta.url), { type: 'module' });
  link.onmessage = (e) => {
    const m = e.data;
    if (m.ev === 'msg') dispatch(m.data);
    else if (m.ev === 'open') { api.connected = true; setConn('connected', 'on'); }
    else if (m.ev === 'close') { api.connected = false; setConn('disconnected — retrying', 'off'); }
  };
  link.postMessage({ cmd: 'connect', url: wsUrl() });
}

async function startPlayer() {
  const { Player } = await import('./player.js');
  let rec = window.BLOCKRUN_RECORDING;
  if (!rec) {
    const r = await fetch(`recording.json${location.search}`);
    if (!r.ok) { setConn(`cannot load the recording (${r.status})`, 'off'); return; }
    rec = await r.json();
  }
  document.body.classList.add('view-mode');
  $('timeline').hidden = false;
  const slider = $('time-slider');
  slider.min = String(rec.t.length ? rec.t[0] : 0);
  slider.max = String(rec.t.length ? rec.t[rec.t.length - 1] : 0);
  slider.step = 'any';
  slider.oninput = () => player.seek(Number(slider.value));
  player = new Player(rec, dispatch);
  api.connected = true;
  setConn('recording', 'on');
  api.player = player;
  player.start();
}

function send(msg) {
  if (player) player.handle(msg);
  else if (link) link.postMessage({ cmd: 'send', msg });
}

function setConn(text, cls) { const el = $('conn'); el.textContent = text; el.className = `badge ${cls}`; }

// ---- server frames ----------------------------------------------------------------------------

async function onHello(h) {
  const first = !hello;
  const sameShape = hello && JSON.stringify(hello.record) === JSON.stringify(h.record) &&
    JSON.stringify(hello.quadcopters) === JSON.stringify(h.quadcopters);
  hello = api.hello = h;
  setRole(h.mode === 'view' ? 'view' : h.role);   // a recording: nobody flies, nothing is dimmed
  if (h.mode === 'view') { document.querySelector('.brand b').textContent = 'view'; document.title = `blockrun view · ${h.diagram}`; }
  document.title = `blockrun fly · ${h.diagram}`;
  $('diagram-name').textContent = h.diagram;
  status.speed = h.speed;
  $('speed').value = String(h.speed);
  renderParams(h.params);
  labelSticks(h.inputs);
  if (first || !sameShape) {
    $('chart-list').innerHTML = '';
    charts = new Charts($('chart-list'), h.record, h.charts);
    const add = $('chart-add');
    add.innerHTML = '<option value="">signal…</option>' + h.record.map((r) => `<option>${r.name}</option>`).join('');
    const hasView = h.quadcopters.length > 0;
    document.body.classList.toggle('no-view', !hasView);
    $('view').hidden = !hasView;
    if (!hasView) { $('charts').prepend($('hud')); document.body.append($('fault')); }   // out of the hidden view
    if (hasView && !scene) {
      // three.js is loaded only when there is something to show in 3D
      const { Scene3D } = await import('./scene.js');
      scene = new Scene3D($('scene'), h.quadcopters);
      scene.setCamera($('camera').value);
    }
  }
  if (scene) scene.clearTrails();
  postInputs();                         // the link learns the role and the inputs
}

function setRole(r) {
  role = r;
  $('role').hidden = role !== 'watch';
  document.body.classList.toggle('watching', role === 'watch');
  if (role === 'control') { effective = [[0, 0], [0, 0]]; sticks[0].show(effective[0]); sticks[1].show(effective[1]); postInputs(); }
}

function onFrame(fr) {
  frameCount += 1;
  api.latest = fr;
  if (probe && matches(fr.inputs, probe.expect)) {
    const ms = performance.now() - probe.t0;
    api.metrics.latencies.push(ms);
    api.metrics.lastLatency = ms;
    probe = null;
  }
  if (charts && player) charts.showRecording(player.rec, fr.k, !player.playing);   // every sample up to now, not just the frames drawn
  else if (charts) charts.push(fr.t, fr.values);
  const q = fr.quads && hello && hello.quadcopters.length ? fr.quads[hello.quadcopters[0].path] : null;
  if (q) {
    speedMps = speedOf(fr, q);
    prevQuad = { t: fr.t, position: q.position };
  }
  if (scene) scene.update(fr, hello.setpoint);
  if (role !== 'control' && fr.inputs) showServerSticks(fr.inputs);
  if (fr.state !== status.state && fr.state) { status.state = fr.state; renderState(); }
}

function speedOf(fr, q) {
  const v = fr.values || {};
  if (['vx', 'vy', 'vz'].every((n) => Number.isFinite(v[n]))) return Math.hypot(v.vx, v.vy, v.vz);
  if (prevQuad && fr.t > prevQuad.t) {
    const d = q.position.map((p, i) => p - prevQuad.position[i]);
    return Math.hypot(...d) / (fr.t - prevQuad.t);
  }
  return speedMps;
}

function onStatus(s) {
  const newFlight = status.flight !== null && s.flight !== status.flight;
  status = { ...status, ...s };
  api.status = s;
  if (s.role && s.role !== role) setRole(s.role);   // a watcher promoted to control
  if (newFlight) {                       // a reset or restart: the flight starts over
    if (scene) scene.clearTrails();
    prevQuad = null;
    if (/^restart/.test(s.message || '')) $('params-msg').textContent = s.message;
  }
  if (s.speed !== undefined) $('speed').value = String(s.speed);
  hud.fault(s.fault);
  renderState();
  if (s.message) log(s.message);
}

function onError(e) {
  api.errors.push(e);
  if (e.code === 'bad_param') $('params-msg').textContent = e.message;
  log(`server: ${e.code}: ${e.message}`, 2.5 * api.messageSeconds);
}

function renderState() {
  const el = $('state');
  el.textContent = status.state;
  el.className = `badge state-${status.state}`;
  const stopped = status.state === 'paused' || status.state === 'fault' || (player && status.state === 'ended');
  $('btn-pause').textContent = stopped ? (player ? 'Play' : 'Resume') : 'Pause';
}

let messageTimer = null;

/** A passing message under the transmitter (a reset, a restart, a server error): shown for
 *  `seconds`, then cleared unless a newer one replaced it. */
function log(text, seconds = api.messageSeconds) {
  const el = $('tx-info');
  el.dataset.message = text;
  renderTxInfo(text);
  const shown = (api.message = { text, cleared: false });
  clearTimeout(messageTimer);
  messageTimer = setTimeout(() => {
    if (api.message === shown) { el.dataset.message = ''; renderTxInfo(); shown.cleared = true; }
  }, seconds * 1000);
}

// ---- sticks and host inputs -------------------------------------------------------------------

/** The sticks in effect: a held on-screen stick, else the keys, else the gamepad. */
function currentSticks() {
  const kv = keys.values();
  const gp = gamepads.poll();
  return [0, 1].map((i) => {
    if (sticks[i].held) return sticks[i].value;
    if (kv[i][0] || kv[i][1]) return kv[i];
    return gp ? gp[i] : [0, 0];
  });
}

/** The value of each host input for the sticks `s`. */
function inputValues(s) {
  const out = {};
  let next = 0;                                      // the next free stick axis for Inports
  const axis = () => {
    const a = INPORT_AXES[next++];
    return a ? s[a[0]][a[1]] : 0;
  };
  for (const inp of hello ? hello.inputs : []) {
    if (inp.kind === 'joystick') out[inp.name] = [s[0][0], s[0][1], s[1][0], s[1][1]];
    else if (!inp.shape || inp.shape.length === 0) out[inp.name] = axis();
    else out[inp.name] = Array.from({ length: inp.shape[0] }, axis);
  }
  return out;
}

function refreshSticks(event) {
  if (role !== 'control') return;
  const s = currentSticks();
  sticks[0].show(s[0]);
  sticks[1].show(s[1]);
  if (JSON.stringify(s) === JSON.stringify(effective)) return;
  effective = s;
  if (event) probe = { t0: event.timeStamp, expect: inputValues(s) };
  postInputs();
}

/** Hand the inputs' values to the link, which sends what changed at once and all at 30 Hz. */
function postInputs() {
  if (!hello || !link) return;
  link.postMessage({ cmd: 'inputs', values: inputValues(effective), control: role === 'control' });
}

function matches(actual, expect) {
  if (!actual) return false;
  for (const [name, v] of Object.entries(expect)) {
    const a = actual[name];
    if (a === undefined) return false;
    const av = Array.isArray(a) ? a : [a], ev = Array.isArray(v) ? v : [v];
    if (av.length !== ev.length || av.some((x, i) => Math.abs(x - ev[i]) > 1e-9)) return false;
  }
  return true;
}

function showServerSticks(inputs) {
  const js = hello.inputs.find((i) => i.kind === 'joystick');
  if (js && inputs[js.name]) {
    const [lx, ly, rx, ry] = inputs[js.name];
    effective = [[lx, ly], [rx, ry]];
    sticks[0].show(effective[0]);
    sticks[1].show(effective[1]);
  }
}

/** The labels under the sticks: for a Joystick its four axes (quad_fl's mapping); otherwise the
 * Inport components on the stick axes they take (INPORT_AXES), and only those: an axis the
 * diagram does not read gets no label, and a stick with none is greyed with a note. */
function labelSticks(inputs) {
  const js = inputs.some((i) => i.kind === 'joystick');
  let names;                                           // [[left ↔, left ↕], [right ↔, right ↕]]
  // quad_fl's mapping (the paper's): right_x -> theta_d (pitch: flies forward), right_y -> phi_d
  // (roll: flies to the right of the red front)
  if (js) names = [['yaw', 'climb'], ['pitch θd', 'roll φd']];
  else {
    names = [[null, null], [null, null]];
    let next = 0;
    for (const i of inputs) {
      const n = !i.shape || !i.shape.length ? 1 : i.shape[0];
      for (let c = 0; c < n; c++, next++) {
        const a = INPORT_AXES[next];
        if (a) names[a[0]][a[1]] = n === 1 ? i.name : `${i.name}[${c}]`;
      }
    }
  }
  ['left', 'right'].forEach((side, k) => {
    const [h, v] = names[k];
    const parts = [h !== null && `${escapeHtml(h)} ↔`, v !== null && `${escapeHtml(v)} ↕`].filter(Boolean);
    const label = document.querySelector(`[data-testid=stick-${side}-label]`);
    label.innerHTML = parts.length ? `${side}: ${parts.join(' · ')}` : `${side}: <span class="dim">not used by this diagram</span>`;
    $(`stick-${side}`).classList.toggle('unused', !parts.length);
  });
  renderTxInfo();
}

function renderTxInfo(message) {
  const el = $('tx-info');
  const inputs = hello ? hello.inputs : [];
  const what = inputs.length ? inputs.map((i) => `<code>${i.name}</code>`).join(', ') : 'no host inputs';
  el.innerHTML = `<div>drives ${what}</div>
    <div class="dim">keys W/S A/D · arrows${gamepads.id ? ' · gamepad' : ''}</div>
    <div class="msg" data-testid="message">${message || el.dataset.message || ''}</div>`;
}

// ---- controls ---------------------------------------------------------------------------------

function command(key) {
  if (key === 'p') togglePause();
  else if (key === '.') send({ type: 'control', action: 'step' });
  else if (key === 'r') send({ type: 'control', action: 'reset' });
  else if (key === 'c') {
    const sel = $('camera');
    sel.selectedIndex = (sel.selectedIndex + 1) % sel.options.length;
    sel.onchange();
  }
}

function togglePause() {
  const paused = status.state === 'paused' || status.state === 'fault' || (player && status.state === 'ended');
  send({ type: 'control', action: paused ? 'resume' : 'pause' });
}

$('btn-pause').onclick = togglePause;
$('btn-step').onclick = () => send({ type: 'control', action: 'step' });
$('btn-reset').onclick = () => send({ type: 'control', action: 'reset' });
$('speed').onchange = (e) => send({ type: 'speed', value: Number(e.target.value) });
$('camera').onchange = () => scene && scene.setCamera($('camera').value);
$('chart-window').onchange = (e) => charts && charts.setWindow(Number(e.target.value));
$('chart-add').onchange = (e) => { if (e.target.value && charts) charts.add([e.target.value]); e.target.value = ''; };
$('btn-settings').onclick = () => {
  const p = $('settings');
  p.hidden = !p.hidden;
  if (!p.hidden) gamepads.renderSettings($('gamepad-settings'));
};

function renderParams(params) {
  const box = $('params-fields');
  box.innerHTML = '';
  for (const [name, value] of Object.entries(params || {})) {
    const row = document.createElement('label');
    row.className = 'param';
    row.textContent = name;
    const inp = document.createElement('input');
    inp.name = name;
    inp.value = String(value);
    inp.dataset.original = inp.value;
    inp.setAttribute('data-testid', `param-${name}`);
    row.append(inp);
    box.append(row);
  }
}

$('params-form').onsubmit = (e) => {
  e.preventDefault();
  const params = {};
  for (const inp of $('params-fields').querySelectorAll('input')) {
    if (inp.value.trim() !== inp.dataset.original) params[inp.name] = inp.value.trim();
  }
  $('params-msg').textContent = Object.keys(params).length ? `restarting with ${Object.keys(params).join(', ')}` : 'restarting';
  send({ type: 'restart', params });
};

// ---- the loops --------------------------------------------------------------------------------

// the keys and the gamepad are polled here too (rAF stops in a hidden tab); 'alive' tells the
// link that the page still runs
setInterval(() => { refreshSticks(null); if (link) link.postMessage({ cmd: 'alive' }); }, 1000 / KEEPALIVE_HZ);

let lastHud = 0;
function animate(now) {
  if (player) {
    player.tick(now);
    if (now - lastHud > 1000 / HUD_HZ && !$('time-slider').matches(':active')) $('time-slider').value = String(player.t);
  } else refreshSticks(null);          // polls the gamepad
  // fps: frames drawn (the 3D view draws only when something changed; without it, page frames)
  if (scene ? scene.render(now) : true) renderCount += 1;
  if (now - lastHud > 1000 / HUD_HZ) {
    lastHud = now;
    const fr = api.latest;
    const quad = fr && fr.quads && hello && hello.quadcopters.length ? fr.quads[hello.quadcopters[0].path] : null;
    hud.render(fr, { speed: status.speed, sticks: effective, fps: api.metrics.fps, latency: api.metrics.lastLatency, quad, speedMps,
      playback: Boolean(player), inputs: !player && hello && !hello.inputs.some((i) => i.kind === 'joystick') && fr ? fr.inputs : null });
  }
  requestAnimationFrame(animate);
}
requestAnimationFrame(animate);

setInterval(() => {                    // rates over the last second
  api.metrics.fps = renderCount;
  api.metrics.framesPerSecond = frameCount;
  renderCount = 0;
  frameCount = 0;
}, 1000);

if (VIEW) startPlayer(); else startLink();
