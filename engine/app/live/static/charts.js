// Live strip charts (uPlot) of chosen `record` signals over a 10-30 s window.
//
// A History keeps every record signal of the last MAX_WINDOW seconds, so a chart added or
// changed later starts with its past. Charts redraw at REDRAW_HZ (the frames come at 60 Hz; a
// chart does not need more). Signals in rad are drawn in degrees (what a person reads).

import uPlot from 'uplot';

const MAX_WINDOW = 30;      // s of history kept
const REDRAW_HZ = 10;
const PALETTE = ['#1d4ed8', '#d62828', '#2a9d8f', '#e9a23b', '#7b2cbf', '#6b7785', '#e76f51', '#118ab2'];

class History {
  constructor(names) { this.names = names; this.clear(); }
  clear() { this.t = []; this.cols = Object.fromEntries(this.names.map((n) => [n, []])); }
  push(t, values) {
    if (this.t.length && t < this.t[this.t.length - 1]) this.clear();   // reset: time went back
    if (this.t.length && t === this.t[this.t.length - 1]) return;       // paused: the same frame
    this.t.push(t);
    for (const n of this.names) this.cols[n].push(Number.isFinite(values[n]) ? values[n] : null);
    // trim in chunks (cheap amortized) once the oldest sample is well out of the window
    if (t - this.t[0] > MAX_WINDOW * 1.2) {
      const cut = this.t.findIndex((s) => s >= t - MAX_WINDOW);
      this.t.splice(0, cut);
      for (const n of this.names) this.cols[n].splice(0, cut);
    }
  }
}

export class Charts {
  /** @param {HTMLElement} list  where the chart cards go
   *  @param {{name: string, unit: string}[]} record  from the hello frame
   *  @param {string[][]} groups  the default chart groups (hello.charts) */
  constructor(list, record, groups) {
    this.list = list;
    this.units = Object.fromEntries(record.map((r) => [r.name, r.unit || '']));
    this.names = record.map((r) => r.name);
    this.history = new History(this.names);
    this.window = 20;
    this.charts = [];
    this._last = 0;
    const known = (g) => g.filter((n) => n in this.units);
    const start = (groups && groups.length ? groups.map(known) : [this.names.slice(0, 4)]).filter((g) => g.length);
    start.forEach((g) => this.add(g));
    new ResizeObserver(() => this._resize()).observe(list);
  }

  _scale(name) { return this.units[name] === 'rad' ? 180 / Math.PI : 1; }
  _unit(name) { return this.units[name] === 'rad' ? 'deg' : this.units[name]; }

  /** A new chart of these signals (a card with its own signal picker and a close button). */
  add(signals) {
    const card = document.createElement('div');
    card.className = 'chart';
    card.setAttribute('data-testid', 'chart');
    const bar = document.createElement('div');
    bar.className = 'chart-bar';
    const pick = document.createElement('select');
    pick.setAttribute('data-testid', 'chart-signal-add');
    pick.innerHTML = '<option value="">+ signal</option>' +
      this.names.map((n) => `<option value="${n}">${n}</option>`).join('');
    const close = document.createElement('button');
    close.textContent = '×';
    close.title = 'remove this chart';
    close.setAttribute('data-testid', 'chart-close');
    bar.append(pick, close);
    const plotEl = document.createElement('div');
    card.append(bar, plotEl);
    this.list.append(card);
    const chart = { card, plotEl, signals: signals.slice(), plot: null };
    pick.onchange = () => {
      if (pick.value && !chart.signals.includes(pick.value)) { chart.signals.push(pick.value); this._build(chart); }
      pick.value = '';
    };
    close.onclick = () => { chart.plot && chart.plot.destroy(); card.remove(); this.charts = this.charts.filter((c) => c !== chart); };
    this.charts.push(chart);
    this._build(chart);
  }

  _build(chart) {
    if (chart.plot) chart.plot.destroy();
    chart.card.dataset.signals = chart.signals.join(',');
    const units = [...new Set(chart.signals.map((n) => this._unit(n)))].join(', ');
    const opts = {
      width: Math.max(200, this.list.clientWidth - 16),
      height: 150,
      legend: { live: false },
      cursor: { show: false },
      scales: {
        x: { time: false, range: (u, min, max) => [Math.max(0, max - this.window), Math.max(max, this.window)] },
        // a signal that varies by less than 1e-6 (a constant, or rounding noise) gets a band of
        // +-1 around it: uPlot's default would be 0..100, or ticks all labelled 0
        y: { range: (u, min, max) => (min === null || max - min < 1e-6 ? [(min || 0) - 1, (max || 0) + 1] : uPlot.rangeNum(min, max, 0.1, true)) },
      },
      axes: [{ size: 28 }, { label: units, size: 52, labelSize: 14 }],
      series: [{ label: 't [s]' }, ...chart.signals.map((n, i) => ({
        label: n, stroke: PALETTE[i % PALETTE.length], width: 1.5,
        // a desired value (name ending in _d) dashed, like the plots of 'blockrun plot'
        dash: n.endsWith('_d') ? [6, 4] : undefined, points: { show: false },
      }))],
    };
    chart.plot = new uPlot(opts, this._data(chart), chart.plotEl);
  }

  _data(chart) {
    const h = this.history;
    return [h.t, ...chart.signals.map((n) => {
      const k = this._scale(n);
      return k === 1 ? h.cols[n] : h.cols[n].map((v) => (v === null ? null : v * k));
    })];
  }

  /** Playback: the history is the recording's samples of the last MAX_WINDOW s up to sample i
   * (`force`: redraw now, e.g. paused on a seek). */
  showRecording(rec, i, force = false) {
    const now = performance.now();
    if (!force && now - this._last < 1000 / REDRAW_HZ) return;
    this._last = now;
    let i0 = i;
    while (i0 > 0 && rec.t[i0 - 1] >= rec.t[i] - MAX_WINDOW) i0 -= 1;
    const h = this.history;
    h.t = rec.t.slice(i0, i + 1);
    for (const n of h.names) h.cols[n] = rec.columns[n] ? rec.columns[n].slice(i0, i + 1) : h.t.map(() => null);
    this.redraw();
  }

  setWindow(seconds) { this.window = seconds; this.redraw(true); }

  /** Take a frame's values; redraw at most REDRAW_HZ times a second. */
  push(t, values) {
    this.history.push(t, values);
    const now = performance.now();
    if (now - this._last >= 1000 / REDRAW_HZ) { this._last = now; this.redraw(); }
  }

  redraw() {
    for (const c of this.charts) {
      c.plot.setData(this._data(c));
      c.card.dataset.points = String(this.history.t.length);
    }
  }

  _resize() {
    const w = Math.max(200, this.list.clientWidth - 16);
    for (const c of this.charts) c.plot.setSize({ width: w, height: 150 });
  }
}
