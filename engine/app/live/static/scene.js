// The 3D view (three.js): each QuadcopterDynamics block as a body, four arms and four rotors,
// its planar shadow on a ground grid, its trail, and the set point as a ghost marker.
//
// Frames: the simulation's world frame is X, Y horizontal and Z up; three.js is Y up. Every
// object lives in one group `world` rotated by -90 deg about X, which maps world (X, Y, Z) to
// three.js (X, Z, -Y) (a proper rotation: right-handed stays right-handed), so inside it the
// simulation's coordinates are used as they are. Attitude: R = Rz(psi) Ry(theta) Rx(phi) (ZYX),
// phi about X, theta about Y, psi about Z; three.js's Euler order 'ZYX' is that same matrix.
// Rotor i sits at (+lx, +ly), (-lx, +ly), (-lx, -ly), (+lx, -ly) for i = 1..4 in the body
// frame; the front (+X_B, rotors 1 and 4) is red.

import * as THREE from 'three';

export const ROTOR_SIGNS = [[1, 1], [-1, 1], [-1, -1], [1, -1]];
// Rotors turn on screen at 1/25 of their real speed (250 rad/s would strobe at 60 frames/s);
// the sign, i.e. the direction of rotation, is the real one.
const SPIN_SCALE = 1 / 25;
const TRAIL_POINTS = 4000;
const CHASE_LAG_S = 0.3;       // the chase camera's lag [s]
const GROUND_M = 60;           // side of the ground and grid [m]

/** world (X, Y, Z up) -> three.js (Y up) */
export function toThree(x, y, z) { return new THREE.Vector3(x, z, -y); }

function quadModel(lx, ly) {
  const g = new THREE.Group();
  const grey = new THREE.MeshLambertMaterial({ color: 0x39424e });
  const front = new THREE.MeshLambertMaterial({ color: 0xd62828 });
  const arm = Math.hypot(lx, ly);
  const r = Math.min(lx, ly) * 0.6;     // rotor radius: neighbours do not overlap
  g.add(new THREE.Mesh(new THREE.BoxGeometry(lx * 0.8, ly * 0.6, 0.06), grey));
  // the front marker: a red nose on +X_B
  const nose = new THREE.Mesh(new THREE.ConeGeometry(0.035, 0.12, 12), front);
  nose.rotation.z = -Math.PI / 2;       // the cone's axis (+Y) turned to +X
  nose.position.set(lx * 0.4 + 0.06, 0, 0);
  g.add(nose);
  const rotors = [];
  ROTOR_SIGNS.forEach(([sx, sy], i) => {
    const isFront = sx > 0;
    const a = new THREE.Mesh(new THREE.BoxGeometry(arm, 0.025, 0.02), isFront ? front : grey);
    a.position.set(sx * lx / 2, sy * ly / 2, 0);
    a.rotation.z = Math.atan2(sy * ly, sx * lx);
    g.add(a);
    const hub = new THREE.Group();
    hub.position.set(sx * lx, sy * ly, 0.04);
    const disc = new THREE.Mesh(new THREE.CylinderGeometry(r, r, 0.004, 32),
      new THREE.MeshBasicMaterial({ color: 0x8ab4f8, transparent: true, opacity: 0.35, depthWrite: false }));
    disc.rotation.x = Math.PI / 2;      // the cylinder's axis (+Y) turned to +Z_B
    hub.add(disc);
    const blade = new THREE.Mesh(new THREE.BoxGeometry(2 * r, 0.03, 0.006),
      new THREE.MeshLambertMaterial({ color: isFront ? 0xd62828 : 0x222222 }));
    hub.add(blade);
    const motor = new THREE.Mesh(new THREE.CylinderGeometry(0.02, 0.02, 0.05, 12), grey);
    motor.rotation.x = Math.PI / 2;
    motor.position.z = -0.02;
    hub.add(motor);
    g.add(hub);
    rotors.push({ hub, blade, disc, angle: 0, index: i + 1 });
  });
  return { group: g, rotors, size: arm + r };
}

function ghostModel(size) {
  const g = new THREE.Group();
  const mat = new THREE.MeshBasicMaterial({ color: 0x2a9d8f, transparent: true, opacity: 0.45, depthWrite: false });
  const ring = new THREE.Mesh(new THREE.TorusGeometry(size, 0.008, 8, 48), mat);   // lies in XY (horizontal)
  g.add(ring);
  const arrow = new THREE.Mesh(new THREE.ConeGeometry(0.04, 0.14, 12), mat);
  arrow.rotation.z = -Math.PI / 2;
  arrow.position.set(size + 0.05, 0, 0);  // points along the desired heading psi_d
  g.add(arrow);
  return g;
}

/** A 1 m grid in the XY plane, every line cut into 1 m segments: a long line that crosses the
 * camera's plane is dropped whole by some rasterizers (SwiftShader), a short one only near it. */
function groundGrid(size) {
  const h = size / 2, pts = [];
  for (let k = -h; k <= h; k += 1) {
    for (let s = -h; s < h; s += 1) {
      pts.push(s, k, 0, s + 1, k, 0);   // along X at y = k
      pts.push(k, s, 0, k, s + 1, 0);   // along Y at x = k
    }
  }
  const geom = new THREE.BufferGeometry();
  geom.setAttribute('position', new THREE.Float32BufferAttribute(pts, 3));
  return new THREE.LineSegments(geom, new THREE.LineBasicMaterial({ color: 0x9aa6b2 }));
}

/** True when WebGL runs on a software rasterizer. */
function softwareRenderer() {
  const gl = document.createElement('canvas').getContext('webgl2') || document.createElement('canvas').getContext('webgl');
  if (!gl) return false;
  const ext = gl.getExtension('WEBGL_debug_renderer_info');
  const name = String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
  const lose = gl.getExtension('WEBGL_lose_context');
  if (lose) lose.loseContext();
  return /swiftshader|llvmpipe|software/i.test(name);
}

export class Scene3D {
  /** @param {HTMLCanvasElement} canvas
   *  @param {{path: string, lx: number, ly: number}[]} quads  from the hello frame */
  constructor(canvas, quads) {
    this.canvas = canvas;
    // A software renderer (SwiftShader, llvmpipe: no GPU) draws without multisampling and at one
    // pixel per CSS pixel: several times the frame rate for slightly jagged edges.
    const soft = softwareRenderer();
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: !soft });
    this.renderer.setPixelRatio(soft ? 1 : Math.min(window.devicePixelRatio || 1, 2));
    this.software = soft;
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0xdfe7ef);
    this.scene.fog = new THREE.Fog(0xdfe7ef, 15, 40);
    this.camera = new THREE.PerspectiveCamera(55, 1, 0.05, 200);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8d8d8d, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(3, 10, 2);
    this.scene.add(sun);

    this.world = new THREE.Group();
    this.world.rotation.x = -Math.PI / 2;   // world Z up -> three.js Y up (see the header)
    this.scene.add(this.world);
    // the ground: a plane and a 1 m grid that follow the quadcopter in whole metres (so they
    // look endless and the lines stay put under it)
    this.ground = new THREE.Group();
    const plane = new THREE.Mesh(new THREE.PlaneGeometry(GROUND_M, GROUND_M),
      // pushed back in depth: the grid and the shadow on it never fight with it far away
      new THREE.MeshBasicMaterial({ color: 0xcfd8dc, polygonOffset: true, polygonOffsetFactor: 2, polygonOffsetUnits: 2 }));
    this.ground.add(plane);
    this.ground.add(groundGrid(GROUND_M));
    this.world.add(this.ground);
    const axes = new THREE.AxesHelper(1.0); // X red, Y green, Z blue at the origin
    axes.position.z = 0.002;
    this.world.add(axes);

    this.quads = quads.map((q) => this._addQuad(q));
    this.mode = 'chase';
    this.orbit = { az: -2.3, el: 0.45, dist: 3.5 };
    this.dirty = true;
    this._camPos = null;
    this._bindOrbit();
    new ResizeObserver(() => this._resize()).observe(canvas.parentElement);
    this._resize();
  }

  _addQuad(q) {
    const model = quadModel(q.lx, q.ly);
    this.world.add(model.group);
    // the planar shadow of a light straight above: the same meshes flattened onto z = 0
    const shadow = quadModel(q.lx, q.ly);
    const dark = new THREE.MeshBasicMaterial({ color: 0x000000, transparent: true, opacity: 0.28, depthWrite: false });
    shadow.group.traverse((o) => { if (o.isMesh) o.material = dark; });
    shadow.group.matrixAutoUpdate = false;
    this.world.add(shadow.group);
    const trailGeom = new THREE.BufferGeometry();
    trailGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(TRAIL_POINTS * 3), 3));
    trailGeom.setDrawRange(0, 0);
    const trail = new THREE.Line(trailGeom, new THREE.LineBasicMaterial({ color: 0x1d4ed8 }));
    trail.frustumCulled = false;
    this.world.add(trail);
    const ghost = ghostModel(model.size);
    ghost.visible = false;
    this.world.add(ghost);
    return { path: q.path, model, shadow, trail, trailN: 0, ghost, lastT: null, pos: [0, 0, 0], psi: 0 };
  }

  _bindOrbit() {
    let drag = null;
    this.canvas.addEventListener('pointerdown', (e) => {
      if (this.mode !== 'orbit') return;
      drag = { x: e.clientX, y: e.clientY, az: this.orbit.az, el: this.orbit.el };
      this.canvas.setPointerCapture(e.pointerId);
    });
    this.canvas.addEventListener('pointermove', (e) => {
      if (!drag) return;
      this.orbit.az = drag.az - (e.clientX - drag.x) * 0.008;
      this.orbit.el = Math.max(-0.1, Math.min(1.5, drag.el + (e.clientY - drag.y) * 0.008));
      this.dirty = true;
    });
    const end = () => { drag = null; };
    this.canvas.addEventListener('pointerup', end);
    this.canvas.addEventListener('pointercancel', end);
    this.canvas.addEventListener('wheel', (e) => {
      if (this.mode !== 'orbit') return;
      e.preventDefault();
      this.orbit.dist = Math.max(0.5, Math.min(40, this.orbit.dist * Math.exp(e.deltaY * 0.001)));
      this.dirty = true;
    }, { passive: false });
  }

  _resize() {
    const el = this.canvas.parentElement;
    const w = Math.max(1, el.clientWidth), h = Math.max(1, el.clientHeight);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  /** Clear the trails (after a reset or restart: the flight starts over). */
  clearTrails() {
    for (const q of this.quads) { q.trailN = 0; q.trail.geometry.setDrawRange(0, 0); q.lastT = null; }
  }

  /** Apply one state frame. `setpoint` maps z, psi, x, y to record names (or null). */
  update(frame, setpoint) {
    this.dirty = true;
    for (const q of this.quads) {
      const s = frame.quads && frame.quads[q.path];
      // after a fault a quadcopter's values may be missing (NaN/Inf are sent as null)
      if (!s || s.position.length !== 3 || s.angles.length !== 3 || ![...s.position, ...s.angles].every(Number.isFinite)) continue;
      const [x, y, z] = s.position, [phi, theta, psi] = s.angles;
      const g = q.model.group;
      g.position.set(x, y, z);
      g.rotation.set(phi, theta, psi, 'ZYX');
      g.updateMatrix();
      // flatten onto the ground (z = 1 mm, above the grid): S(1, 1, 0) then lift
      const flat = new THREE.Matrix4().set(1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0.001, 0, 0, 0, 1);
      q.shadow.group.matrix.multiplyMatrices(flat, g.matrix);
      const dtSim = q.lastT === null ? 0 : Math.max(0, frame.t - q.lastT);
      q.lastT = frame.t;
      q.model.rotors.forEach((r, i) => {
        const w = Number.isFinite(s.omega[i]) ? s.omega[i] : 0;
        r.angle = (r.angle + w * dtSim * SPIN_SCALE) % (2 * Math.PI);
        r.blade.rotation.z = r.angle;
        q.shadow.rotors[i].blade.rotation.z = r.angle;
        r.disc.material.opacity = 0.15 + 0.35 * Math.min(1, Math.abs(w) / 400);
        r.disc.material.color.setHex(w >= 0 ? 0x8ab4f8 : 0xf4a261);  // + blue, - orange
      });
      this._trailPush(q, x, y, z);
      q.pos = [x, y, z];
      q.psi = psi;
      this._ghost(q, frame.values || {}, setpoint || {});
    }
  }

  _trailPush(q, x, y, z) {
    const arr = q.trail.geometry.attributes.position.array;
    if (q.trailN > 0) {
      const i = (q.trailN - 1) * 3;
      if (Math.abs(arr[i] - x) + Math.abs(arr[i + 1] - y) + Math.abs(arr[i + 2] - z) < 0.005) return;
    }
    if (q.trailN === TRAIL_POINTS) {      // full: keep the newer half
      arr.copyWithin(0, (TRAIL_POINTS / 2) * 3);
      q.trailN = TRAIL_POINTS / 2;
    }
    arr.set([x, y, z], q.trailN * 3);
    q.trailN += 1;
    q.trail.geometry.setDrawRange(0, q.trailN);
    q.trail.geometry.attributes.position.needsUpdate = true;
  }

  _ghost(q, values, sp) {
    const val = (name, fallback) => (name && Number.isFinite(values[name]) ? values[name] : fallback);
    if (!sp.z && !sp.psi && !sp.x && !sp.y) { q.ghost.visible = false; return; }
    q.ghost.visible = true;
    // without a recorded x/y set point the ghost stands on the quadcopter's own vertical
    q.ghost.position.set(val(sp.x, q.pos[0]), val(sp.y, q.pos[1]), val(sp.z, q.pos[2]));
    q.ghost.rotation.set(0, 0, val(sp.psi, q.psi));
  }

  setCamera(mode) { this.mode = mode; this._camPos = null; this.dirty = true; }

  /** Draw, if anything changed since the last call (a frame, the camera, the size): an idle
   * view costs nothing, which leaves the CPU to the simulation on a small machine. */
  render(now = performance.now()) {
    const dt = this._lastRender === undefined ? 0 : Math.min(1, (now - this._lastRender) / 1000);
    this._lastRender = now;
    const q = this.quads[0];
    const [x, y, z] = q ? q.pos : [0, 0, 0];
    const psi = q ? q.psi : 0;
    this.ground.position.set(Math.round(x), Math.round(y), 0);
    const p = toThree(x, y, z);
    let want;
    if (this.mode === 'chase') {
      // behind the heading and above, so the front (red) points into the screen
      want = toThree(x - 2.2 * Math.cos(psi), y - 2.2 * Math.sin(psi), z + 1.0);
      this.camera.up.set(0, 1, 0);
    } else if (this.mode === 'top') {
      want = toThree(x, y, z + 7);
      this.camera.up.copy(toThree(0, 1, 0));   // +Y up on the screen, +X to the right
    } else {
      const o = this.orbit;
      want = toThree(x + o.dist * Math.cos(o.el) * Math.cos(o.az), y + o.dist * Math.cos(o.el) * Math.sin(o.az),
        z + o.dist * Math.sin(o.el));
      this.camera.up.set(0, 1, 0);
    }
    if (!this._camPos || this.mode !== 'chase') this._camPos = want.clone();
    // the chase camera follows with a lag of CHASE_LAG_S (a first-order filter in wall time)
    else this._camPos.lerp(want, 1 - Math.exp(-dt / CHASE_LAG_S));
    const settling = this._camPos.distanceTo(want) > 1e-3;
    if (!this.dirty && !settling) return false;
    this.dirty = false;
    this.camera.position.copy(this._camPos);
    this.camera.lookAt(p);
    this.renderer.render(this.scene, this.camera);
    this.renderCount = (this.renderCount || 0) + 1;
    return true;
  }
}
