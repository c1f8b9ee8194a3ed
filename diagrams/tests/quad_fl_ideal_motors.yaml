# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: quad_fl_ideal_motors
description: >
  Test variant of quad_fl.yaml with ideal motors: the controller's required rotor speeds
  Omega_i* (eq. 9) drive QuadcopterDynamics directly, no ElectricMotor (eq. 8) in between.
  The controller is the flagship's (../quad_fl/controller.yaml) and the scenario the same
  Figure 4 sequence. With exact thrust, eq. (10) makes z obey e'' + k2_z e' + k1_z e = 0
  exactly, so z(t) can be checked against the analytic response. The controller's motor
  speed input reads Omega* itself (the motors are ideal), so its voltage output is the
  steady-state voltage Omega*/Omega_idle; nothing uses it.
params:
  m: 5.0
  g: 9.8
  Ix: 0.078
  Iy: 0.078
  Iz: 0.1367
  k: 1.9851e-4
  b: 7.436e-6
  lx: 0.2
  ly: 0.25
  kd: 0.1536
  Omega_idle: rpm(3246)
  tc: 0.1
  k1_x: 0.05
  k2_x: 0.75
  k1_y: 0.05
  k2_y: 0.75
  k1_z: 2.0
  k2_z: 10.0
  k1_phi: 12.0
  k2_phi: 4.0
  k1_theta: 12.0
  k2_theta: 4.0
  k1_psi: 1.0
  k2_psi: 5.0
  k_m: 200.0
  climb_rate_max: 1.0
  yaw_rate_max: deg(45)
  tilt_max: deg(30)
  small_angle: 0
simulation: {t_end: 25.0, dt: 1.0e-3, solver: rk4}
blocks:
  joystick:
    type: Joystick
    source: script
    script:               # the Figure 4 sequence of quad_fl.yaml
      - [0.0,  0.0, 0.0, 0.0, 0.0]
      - [1.0,  0.0, 0.5, 0.0, 0.0]
      - [3.0,  0.0, 0.0, 0.0, 0.0]
      - [6.0, -1.0, 0.0, 0.0, 0.0]
      - [9.0,  0.0, 0.0, 0.0, 0.0]
      - [12.0, 0.0, 0.0, 0.0, 1.0]
      - [15.0, 0.0, 0.0, 0.0, 0.0]
  controller:
    type: Subsystem
    diagram: ../quad_fl/controller.yaml
    params: {m: m, g: g, Ix: Ix, Iy: Iy, Iz: Iz, k: k, b: b, lx: lx, ly: ly, kd: kd,
             Omega_idle: Omega_idle, tc: tc, k1_x: k1_x, k2_x: k2_x, k1_y: k1_y, k2_y: k2_y,
             k1_z: k1_z, k2_z: k2_z, k1_phi: k1_phi, k2_phi: k2_phi, k1_theta: k1_theta,
             k2_theta: k2_theta, k1_psi: k1_psi, k2_psi: k2_psi, k_m: k_m,
             climb_rate_max: climb_rate_max, yaw_rate_max: yaw_rate_max, tilt_max: tilt_max,
             small_angle: small_angle}
    inputs: {left_x: joystick.left_x, left_y: joystick.left_y, right_x: joystick.right_x,
             right_y: joystick.right_y, position: quad.position, velocity: quad.velocity,
             angles: quad.angles, rates: quad.rates, omega: controller.omega_star}
  quad: {type: QuadcopterDynamics, m: m, g: g, Ix: Ix, Iy: Iy, Iz: Iz, k: k, b: b, lx: lx, ly: ly,
         kd: kd, inputs: [controller.omega_star]}
  pos: {type: Demux, n: 3, inputs: [quad.position]}
  vel: {type: Demux, n: 3, inputs: [quad.velocity]}
  ang: {type: Demux, n: 3, inputs: [quad.angles]}
record:
  x: pos.out1
  y: pos.out2
  z: pos.out3
  vz: vel.out3
  phi: ang.out1
  psi: ang.out3
  z_d: {signal: controller.z_d, unit: m}
  omega_star: controller.omega_star
