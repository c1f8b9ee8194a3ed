// A physical gamepad or USB RC transmitter through the browser's Gamepad API.
//
// Four channels feed the two sticks: yaw (left x), climb (left y), roll (right x), pitch
// (right y). Each channel reads one axis of the device, optionally inverted, through a dead
// band: out = sign(a) * max(|a| - db, 0) / (1 - db). Mode 2 (the default; climb and yaw on the
// left) and mode 1 (pitch and yaw on the left, climb and roll on the right) set the default
// axes for a standard-mapping gamepad, whose y axes grow downward (hence inverted by default).
// The settings are remembered in localStorage.

const KEY = 'blockrun.gamepad';
export const CHANNELS = ['yaw', 'climb', 'roll', 'pitch'];  // left_x, left_y, right_x, right_y

/** Default axis and inversion per channel for a standard gamepad (axes 0, 1 left x, y; 2, 3 right). */
export function modeDefaults(mode) {
  const axes = mode === 1 ? { yaw: 0, climb: 3, roll: 2, pitch: 1 } : { yaw: 0, climb: 1, roll: 2, pitch: 3 };
  return {
    mode,
    deadband: 0.05,
    channels: Object.fromEntries(CHANNELS.map((c) => [c, { axis: axes[c], invert: c === 'climb' || c === 'pitch' }])),
  };
}

export function loadSettings() {
  try {
    const s = JSON.parse(localStorage.getItem(KEY));
    if (s && (s.mode === 1 || s.mode === 2) && s.channels && CHANNELS.every((c) => s.channels[c])) return s;
  } catch (e) { /* no or unreadable settings: the defaults */ }
  return modeDefaults(2);
}

export function saveSettings(s) {
  try { localStorage.setItem(KEY, JSON.stringify(s)); } catch (e) { /* private mode: not remembered */ }
}

function deadband(a, db) {
  const m = Math.abs(a) - db;
  return m <= 0 ? 0 : Math.sign(a) * Math.min(1, m / (1 - db));
}

export class Gamepads {
  constructor() {
    this.settings = loadSettings();
    this.id = null;         // the device in use, or null
    this.raw = [];          // its raw axes
  }

  /** Poll the first connected device: [left, right] stick values, or null without a device. */
  poll() {
    const pads = (navigator.getGamepads ? Array.from(navigator.getGamepads()) : []).filter((p) => p && p.connected);
    if (!pads.length) { this.id = null; this.raw = []; return null; }
    const pad = pads[0];
    this.id = pad.id;
    this.raw = Array.from(pad.axes);
    const s = this.settings;
    const ch = (name) => {
      const c = s.channels[name];
      const a = Number(this.raw[c.axis]) || 0;
      return deadband(c.invert ? -a : a, s.deadband);
    };
    return [[ch('yaw'), ch('climb')], [ch('roll'), ch('pitch')]];
  }

  /** The settings form: mode, dead band, and per channel its axis and inversion. */
  renderSettings(el) {
    const s = this.settings;
    const rows = CHANNELS.map((c) => `
      <tr><td>${c}</td>
      <td><input type="number" min="0" max="15" step="1" value="${s.channels[c].axis}" data-ch="${c}" data-k="axis" data-testid="gp-axis-${c}"></td>
      <td><input type="checkbox" ${s.channels[c].invert ? 'checked' : ''} data-ch="${c}" data-k="invert" data-testid="gp-invert-${c}"></td></tr>`).join('');
    el.innerHTML = `
      <div class="gp-status" data-testid="gamepad-status">${this.id ? 'device: ' + escapeHtml(this.id) : 'no device (press a button on it to wake it)'}</div>
      <label>mode <select data-testid="gp-mode"><option value="2" ${s.mode === 2 ? 'selected' : ''}>mode 2 (climb on the left)</option>
        <option value="1" ${s.mode === 1 ? 'selected' : ''}>mode 1 (climb on the right)</option></select></label>
      <label>dead band <input type="number" min="0" max="0.5" step="0.01" value="${s.deadband}" data-testid="gp-deadband"></label>
      <table><tr><th>channel</th><th>axis</th><th>invert</th></tr>${rows}</table>`;
    el.querySelector('[data-testid=gp-mode]').onchange = (e) => {
      this.settings = modeDefaults(Number(e.target.value));
      this.settings.deadband = s.deadband;
      saveSettings(this.settings);
      this.renderSettings(el);
    };
    el.querySelector('[data-testid=gp-deadband]').onchange = (e) => {
      const v = Number(e.target.value);
      if (v >= 0 && v <= 0.5) { this.settings.deadband = v; saveSettings(this.settings); }
    };
    el.querySelectorAll('input[data-ch]').forEach((inp) => {
      inp.onchange = () => {
        const c = this.settings.channels[inp.dataset.ch];
        if (inp.dataset.k === 'invert') c.invert = inp.checked;
        else if (Number.isInteger(Number(inp.value)) && Number(inp.value) >= 0) c.axis = Number(inp.value);
        saveSettings(this.settings);
      };
    });
  }
}

export function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
}
