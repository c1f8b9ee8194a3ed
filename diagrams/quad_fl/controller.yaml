# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: controller
description: >
  The feedback-linearization controller of the paper's Figure 3, wired from library
  blocks: stick mapping, vertical motion (eq. 10), horizontal motion (eqs. 13, 15, 16),
  attitude (eq. 11), rotor speeds (eq. 9) and motor voltages (eq. 18). Inputs: the four
  stick values, the sensor readings and the motors' own speeds; output: the four voltages.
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
  x0: 0.0
  y0: 0.0
  z0: 0.0
  psi0: 0.0
blocks:
  left_x:   {type: Inport}
  left_y:   {type: Inport}
  right_x:  {type: Inport}
  right_y:  {type: Inport}
  position: {type: Inport, shape: [3]}     # measured x, y, z [m]
  velocity: {type: Inport, shape: [3]}     # measured x', y', z' [m/s]
  angles:   {type: Inport, shape: [3]}     # measured phi, theta, psi [rad]
  rates:    {type: Inport, shape: [3]}     # measured phi', theta', psi' [rad/s]
  omega:    {type: Inport, shape: [4]}     # motor speeds [rad/s]
  pos:      {type: Demux, n: 3, inputs: [position]}
  vel:      {type: Demux, n: 3, inputs: [velocity]}
  ang:      {type: Demux, n: 3, inputs: [angles]}
  rat:      {type: Demux, n: 3, inputs: [rates]}
  speed:    {type: Norm, inputs: [velocity]}
  sticks:
    type: Subsystem
    diagram: sticks.yaml
    params: {climb_rate_max: climb_rate_max, yaw_rate_max: yaw_rate_max, tilt_max: tilt_max,
             z0: z0, psi0: psi0}
    inputs: [left_x, left_y, right_x, right_y]
  vertical:
    type: Subsystem
    diagram: vertical.yaml
    params: {m: m, g: g, kd: kd, k1_z: k1_z, k2_z: k2_z}
    inputs: {z: pos.out3, vz: vel.out3, z_d: sticks.z_d, z_dot_d: sticks.z_dot_d, speed: speed,
             phi: ang.out1, theta: ang.out2}
  horizontal:
    type: Subsystem
    diagram: horizontal.yaml
    params: {m: m, g: g, kd: kd, k1_x: k1_x, k2_x: k2_x, k1_y: k1_y, k2_y: k2_y,
             tilt_max: tilt_max, small_angle: small_angle, x0: x0, y0: y0}
    inputs: {x: pos.out1, y: pos.out2, vx: vel.out1, vy: vel.out2, vz: vel.out3, psi: ang.out3,
             a3: vertical.a3_star, speed: speed, deflected: sticks.deflected,
             phi_stick: sticks.phi_stick, theta_stick: sticks.theta_stick}
  attitude:
    type: Subsystem
    diagram: attitude.yaml
    params: {Ix: Ix, Iy: Iy, Iz: Iz, k1_phi: k1_phi, k2_phi: k2_phi, k1_theta: k1_theta,
             k2_theta: k2_theta, k1_psi: k1_psi, k2_psi: k2_psi}
    inputs: {phi: ang.out1, theta: ang.out2, psi: ang.out3,
             phi_dot: rat.out1, theta_dot: rat.out2, psi_dot: rat.out3,
             phi_d: horizontal.phi_d, theta_d: horizontal.theta_d, psi_d: sticks.psi_d,
             phi_dot_d: sticks.rate_zero, theta_dot_d: sticks.rate_zero, psi_dot_d: sticks.psi_dot_d}
  rotors:
    type: Subsystem
    diagram: rotors.yaml
    params: {k: k, b: b, lx: lx, ly: ly}
    inputs: {thrust: vertical.thrust, tau_phi: attitude.tau_phi, tau_theta: attitude.tau_theta,
             tau_psi: attitude.tau_psi}
  voltages:
    type: Subsystem
    diagram: voltages.yaml
    params: {tc: tc, k_m: k_m, Omega_idle: Omega_idle}
    inputs: {omega: omega, omega_star: rotors.omega_star}
  u:          {type: Outport, inputs: [voltages.u]}
  omega_star: {type: Outport, inputs: [rotors.omega_star]}
  z_d:        {type: Outport, inputs: [sticks.z_d]}
  psi_d:      {type: Outport, inputs: [sticks.psi_d]}
  phi_d:      {type: Outport, inputs: [horizontal.phi_d]}
  theta_d:    {type: Outport, inputs: [horizontal.theta_d]}
  thrust:     {type: Outport, inputs: [vertical.thrust]}
