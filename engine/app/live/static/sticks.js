// The virtual remote controller (the paper's Figure 2): two on-screen sticks and the keyboard.
//
// A stick's value is [x, y] in [-1, 1]^2, right and up positive (a transmitter's convention:
// pushing the stick away from you is +y). Dragging from the area's centre by the area's radius is
// full deflection; on release the stick springs back to the centre like a transmitter's.
// Pointer events cover mouse, pen and touch alike.

const clip = (v) => Math.max(-1, Math.min(1, v));

export class Stick {
  /** @param {HTMLElement} el  the stick area (its knob is the child `.knob`)
   *  @param {(value: number[], event: PointerEvent|null) => void} onChange */
  constructor(el, onChange) {
    this.el = el;
    this.knob = el.querySelector('.knob');
    this.onChange = onChange;
    this.pointer = null;      // id of the pointer holding the stick, or null
    this.value = [0, 0];      // the pointer's deflection (0, 0 when not held)
    this.shown = [0, 0];      // what the knob shows (the effective value, any source)
    el.addEventListener('pointerdown', (e) => this._down(e));
    el.addEventListener('pointermove', (e) => this._move(e));
    el.addEventListener('pointerup', (e) => this._up(e));
    el.addEventListener('pointercancel', (e) => this._up(e));
    el.addEventListener('lostpointercapture', (e) => this._up(e));
    // no page scrolling or zooming while a finger flies the stick
    el.style.touchAction = 'none';
  }

  get held() { return this.pointer !== null; }

  _deflection(e) {
    const r = this.el.getBoundingClientRect();
    const radius = r.width / 2;
    const x = (e.clientX - (r.left + r.width / 2)) / radius;
    const y = -(e.clientY - (r.top + r.height / 2)) / radius;   // screen y grows downward
    // the knob moves in a square gate like a transmitter's: each axis clips on its own
    return [clip(x), clip(y)];
  }

  _down(e) {
    if (this.pointer !== null || e.button > 0) return;
    this.pointer = e.pointerId;
    this.el.setPointerCapture(e.pointerId);
    this.el.classList.add('held');
    this._set(this._deflection(e), e);
    e.preventDefault();
  }

  _move(e) {
    if (e.pointerId !== this.pointer) return;
    this._set(this._deflection(e), e);
  }

  _up(e) {
    if (e.pointerId !== this.pointer) return;
    this.pointer = null;
    this.el.classList.remove('held');
    this._set([0, 0], e);   // spring back to the centre
  }

  _set(v, e) {
    if (v[0] === this.value[0] && v[1] === this.value[1]) return;
    this.value = v;
    this.onChange(v, e);
  }

  /** Draw the knob at the effective value (pointer, keys or gamepad). */
  show(v) {
    if (v[0] === this.shown[0] && v[1] === this.shown[1]) return;
    this.shown = v.slice();
    // 50% of the area's size is its radius; the knob is centred with its own transform
    this.knob.style.left = `${50 + 50 * v[0]}%`;
    this.knob.style.top = `${50 - 50 * v[1]}%`;
  }
}

/** Keyboard bindings: W/S, A/D move the left stick, the arrows the right stick (full deflection
 * while held, centre on release). Other keys go to `onCommand(key)` (P, '.', R, C). */
export class Keys {
  constructor(onChange, onCommand) {
    this.down = new Set();
    this.onChange = onChange;
    this.onCommand = onCommand;
    const stick = new Set(['KeyW', 'KeyS', 'KeyA', 'KeyD', 'ArrowUp', 'ArrowDown', 'ArrowLeft', 'ArrowRight']);
    window.addEventListener('keydown', (e) => {
      if (e.target.closest && e.target.closest('input, select, textarea')) return;  // typing a param
      if (stick.has(e.code)) {
        e.preventDefault();
        if (!this.down.has(e.code)) { this.down.add(e.code); this.onChange(e); }
      } else if (!e.repeat && !e.ctrlKey && !e.metaKey && !e.altKey) {
        this.onCommand(e.key.toLowerCase());
      }
    });
    window.addEventListener('keyup', (e) => {
      if (this.down.delete(e.code)) this.onChange(e);
    });
    // a key released while the window had no focus would otherwise stay held
    window.addEventListener('blur', () => { if (this.down.size) { this.down.clear(); this.onChange(null); } });
  }

  _axis(plus, minus) { return (this.down.has(plus) ? 1 : 0) - (this.down.has(minus) ? 1 : 0); }

  /** [left, right] stick values from the keys held, each [x, y]. */
  values() {
    return [
      [this._axis('KeyD', 'KeyA'), this._axis('KeyW', 'KeyS')],
      [this._axis('ArrowRight', 'ArrowLeft'), this._axis('ArrowUp', 'ArrowDown')],
    ];
  }

  get active() { return this.down.size > 0; }
}
