# yaml-language-server: $schema=../docs/diagram.schema.json
blockrun: 1
name: quad_fl_compact
description: >
  The compact variant of quad_fl.yaml: the same plant, sensors and scenario, with the
  controller written as one Expression block per equation (quad_fl/controller_compact.yaml).
  Quadcopter motion control by feedback linearization, the scheme of Figure 3 of
  "Simulation of quadcopter motion control in virtual environment systems": a virtual
  remote controller (two joysticks) flies a quadcopter (eq. 7) driven by four electric
  motors (eq. 8) through the controller of eqs. (9)-(18), observed by virtual sensors.
  The default scenario is the Figure 4 sequence: take off to 1 m, yaw to -135 degrees,
  tilt phi_d = 30 degrees into horizontal flight, release and hold.
params:
  # Table 1 (SI units; Omega_idle converted from the table's rpm, ERRATA 3)
  m: 5.0              # mass [kg]
  g: 9.8              # gravity [m/s^2]
  Ix: 0.078           # inertia about X_B [kg m^2]
  Iy: 0.078           # inertia about Y_B [kg m^2]
  Iz: 0.1367          # inertia about Z_B [kg m^2]
  k: 1.9851e-4        # lift constant [kg m]
  b: 7.436e-6         # rotor drag constant [kg m^2]
  lx: 0.2             # rotor x offset [m]
  ly: 0.25            # rotor y offset [m]
  kd: 0.1536          # air drag coefficient [kg/m]
  Ms: 200.0           # motor starting torque [N m]
  Omega_idle: rpm(3246)   # motor idle speed [rad/s]
  tc: 0.1             # motor time constant [s]
  # Table 2 (feedback linearization gains)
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
  # remote controller stick mapping
  climb_rate_max: 1.0        # left stick fully up [m/s]
  yaw_rate_max: deg(45)      # left stick fully right [rad/s]
  tilt_max: deg(30)          # right stick fully deflected, and the limit of |phi_d|, |theta_d| [rad]
  deadband: 0.0              # joystick deadband [-]
  # options
  small_angle: 0             # 1: the paper's atan u ~ u, asin u ~ u in eqs. (13), (15)
  rotors_at_rest: 0          # 1: rotors start at rest instead of at hover speed
  omega_hover: sqrt(m * g / (4 * k))              # 248.4 rad/s
  omega0: (1 - rotors_at_rest) * omega_hover      # initial |rotor speed| [rad/s]
simulation: {t_end: 25.0, dt: 1.0e-3, solver: rk4}
blocks:
  joystick:
    type: Joystick
    source: script
    deadband: deadband
    script:               # [t, left_x, left_y, right_x, right_y], held until the next row
      - [0.0,  0.0, 0.0, 0.0, 0.0]     # neutral
      - [1.0,  0.0, 0.5, 0.0, 0.0]     # climb at 0.5 m/s for 2 s: z_d = 1 m
      - [3.0,  0.0, 0.0, 0.0, 0.0]
      - [6.0, -1.0, 0.0, 0.0, 0.0]     # yaw at -45 deg/s for 3 s: psi_d = -135 deg
      - [9.0,  0.0, 0.0, 0.0, 0.0]
      - [12.0, 0.0, 0.0, 0.0, 1.0]     # right stick forward: phi_d = 30 deg
      - [15.0, 0.0, 0.0, 0.0, 0.0]     # released: position hold
  controller:
    type: Subsystem
    diagram: quad_fl/controller_compact.yaml
    params: {m: m, g: g, Ix: Ix, Iy: Iy, Iz: Iz, k: k, b: b, lx: lx, ly: ly, kd: kd,
             Omega_idle: Omega_idle, tc: tc, k1_x: k1_x, k2_x: k2_x, k1_y: k1_y, k2_y: k2_y,
             k1_z: k1_z, k2_z: k2_z, k1_phi: k1_phi, k2_phi: k2_phi, k1_theta: k1_theta,
             k2_theta: k2_theta, k1_psi: k1_psi, k2_psi: k2_psi, k_m: k_m,
             climb_rate_max: climb_rate_max, yaw_rate_max: yaw_rate_max, tilt_max: tilt_max,
             small_angle: small_angle}
    inputs: {left_x: joystick.left_x, left_y: joystick.left_y, right_x: joystick.right_x,
             right_y: joystick.right_y, position: position_sensor.position,
             velocity: position_sensor.velocity, angles: attitude_sensor, rates: rate_sensor,
             omega: rotor_speeds}
  u:      {type: Demux, n: 4, inputs: [controller.u]}
  motor1: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: omega0, inputs: [u.out1]}
  motor2: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: -omega0, inputs: [u.out2]}
  motor3: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: omega0, inputs: [u.out3]}
  motor4: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: -omega0, inputs: [u.out4]}
  rotor_speeds: {type: Mux, n: 4, inputs: [motor1, motor2, motor3, motor4]}
  quad: {type: QuadcopterDynamics, m: m, g: g, Ix: Ix, Iy: Iy, Iz: Iz, k: k, b: b, lx: lx, ly: ly,
         kd: kd, inputs: [rotor_speeds]}
  forces: {type: RotorForces, k: k, b: b, lx: lx, ly: ly, inputs: [rotor_speeds]}
  position_sensor: {type: PositionSensor, inputs: [quad.position, quad.velocity]}
  attitude_sensor: {type: AttitudeSensor, inputs: [quad.angles]}
  rate_sensor:     {type: AngularRateSensor, inputs: [quad.rates]}
  pos: {type: Demux, n: 3, inputs: [quad.position]}
  vel: {type: Demux, n: 3, inputs: [quad.velocity]}
  ang: {type: Demux, n: 3, inputs: [quad.angles]}
record:
  x: pos.out1
  y: pos.out2
  z: pos.out3
  phi: ang.out1
  theta: ang.out2
  psi: ang.out3
  vx: vel.out1
  vy: vel.out2
  vz: vel.out3
  omega1: motor1
  omega2: motor2
  omega3: motor3
  omega4: motor4
  u1: {signal: u.out1, unit: "-"}       # normalized voltage, eq. (18)
  u2: {signal: u.out2, unit: "-"}
  u3: {signal: u.out3, unit: "-"}
  u4: {signal: u.out4, unit: "-"}
  z_d: {signal: controller.z_d, unit: m}
  psi_d: {signal: controller.psi_d, unit: rad}
  phi_d: {signal: controller.phi_d, unit: rad}
  theta_d: {signal: controller.theta_d, unit: rad}
