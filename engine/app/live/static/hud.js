// The head-up display: sim time, real-time factor, altitude, speed, attitude, stick positions,
// the flight's state, and a fault's block, port and time.

import { escapeHtml } from './gamepad.js';

const deg = (r) => (r * 180) / Math.PI;

/** `v` with `n` decimals; a value that rounds to zero is '0.00', never '-0.00'; '–' if not finite. */
export function fixed(v, n = 2) {
  if (!Number.isFinite(v)) return '–';
  const s = v.toFixed(n);
  return Number(s) === 0 ? (0).toFixed(n) : s;
}

/** As `fixed`, with a '+' on positive values (columns of signed numbers line up); zero unsigned. */
export function signed(v, n = 2) {
  const s = fixed(v, n);
  return Number(s) > 0 ? `+${s}` : s;
}

const f = fixed;
const sgn = signed;

export class Hud {
  constructor(el, faultEl) {
    this.el = el;
    this.faultEl = faultEl;
  }

  /** @param frame the last frame; @param info {speed, sticks: [[lx, ly], [rx, ry]], fps, latency, quad,
   *  speedMps, playback: true for a recording (no real-time factor, no sticks), inputs: the frame's
   *  host inputs by name, shown instead of the sticks (a diagram without a Joystick)} */
  render(frame, info) {
    const rows = [];
    const state = frame ? frame.state : 'waiting';
    rows.push(`<div><b data-testid="hud-t">t ${f(frame && frame.t, 3)} s</b>
      <span class="state-${state}" data-testid="hud-state">${state}</span></div>`);
    const rtf = frame && frame.rtf;
    if (info.playback) rows.push(`<div data-testid="hud-rtf">playback ×${info.speed}</div>`);
    else {
      rows.push(`<div class="${frame && frame.behind ? 'behind' : ''}" data-testid="hud-rtf">real time ×${f(rtf, 2)}
        (speed ×${info.speed})${frame && frame.behind ? ' <b>cannot keep up</b>' : ''}</div>`);
    }
    const q = info.quad;
    if (q) {
      const [x, y, z] = q.position, [phi, theta, psi] = q.angles;
      rows.push(`<div data-testid="hud-altitude">altitude ${f(z)} m · speed ${f(info.speedMps)} m/s</div>`);
      rows.push(`<div>x ${sgn(x)} y ${sgn(y)} m</div>`);
      rows.push(`<div data-testid="hud-attitude">φ ${sgn(deg(phi), 1)}° θ ${sgn(deg(theta), 1)}° ψ ${sgn(deg(psi), 1)}°</div>`);
    }
    if (info.inputs) {                 // no Joystick: the host inputs in effect, by name
      const shown = Object.entries(info.inputs).map(([name, v]) =>
        `${escapeHtml(name)} ${Array.isArray(v) ? v.map((x) => sgn(x)).join(' ') : sgn(v)}`);
      rows.push(`<div data-testid="hud-sticks">inputs ${shown.join(' · ') || 'none'}</div>`);
    } else if (!info.playback) {       // a recording has no sticks in effect
      const [l, r] = info.sticks;
      rows.push(`<div data-testid="hud-sticks">sticks L ${sgn(l[0])} ${sgn(l[1])} · R ${sgn(r[0])} ${sgn(r[1])}</div>`);
    }
    rows.push(`<div class="dim">${f(info.fps, 0)} fps${Number.isFinite(info.latency) ? ` · input ${f(info.latency, 0)} ms` : ''}</div>`);
    this.el.innerHTML = rows.join('');
  }

  /** Show or hide the fault box (a status frame's fault: block, port, t, step, message). */
  fault(fault) {
    if (!fault) { this.faultEl.hidden = true; this.faultEl.innerHTML = ''; return; }
    this.faultEl.hidden = false;
    this.faultEl.innerHTML = `<b>Fault — the flight is paused</b>
      <div data-testid="fault-where">block <code>${escapeHtml(fault.block)}</code>, port <code>${escapeHtml(fault.port)}</code>,
      t = ${f(fault.t, 3)} s (step ${escapeHtml(fault.step)})</div>
      <div class="msg">${escapeHtml(fault.message || '')}</div>
      <div class="dim">Reset (R) starts the flight again; Settings → Restart changes params.</div>`;
  }
}
