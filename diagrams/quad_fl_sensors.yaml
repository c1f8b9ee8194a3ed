# yaml-language-server: $schema=../docs/diagram.schema.json
blockrun: 1
name: quad_fl_sensors
description: >
  The Figure 4 flight of quad_fl.yaml (the paper's feedback-linearization controller, its
  joystick script and motors) on the full rigid body (QuadcopterRigidBody), with the
  controller fed by estimates from real sensors instead of the true states: IMU (gyro as the
  rates; gyro, accelerometer and magnetometer through a Mahony AttitudeEstimator for the
  angles), GPS (horizontal position and velocity, 5 Hz, 0.1 s latency, with the accelerometer
  through a KalmanFilter; horizontal_filter: 0 feeds the GPS straight through) and barometer
  (with the accelerometer through a KalmanFilter for altitude and climb rate). use_estimates: 0
  flies the same diagram on the true states. docs/sensors.md gives the degradation.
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
  # sensors and estimators (docs/sensors.md); defaults are the data sheets' figures
  use_estimates: 1           # 1: the controller reads the estimates; 0: the true states (ideal sensors)
  seed: 0                    # noise seed; the four sensors take seed, seed + 1, seed + 2, seed + 3
  gps_latency: 0.1           # GPS fix to output [s], a multiple of dt
  att_kp: 0.2                # AttitudeEstimator k_P [rad/s]: small, as the accelerometer reads thrust in flight
  att_ki: 0.02               # AttitudeEstimator k_I [1/s^2]
  baro_ts: 0.02              # barometer sample time, also the altitude Kalman filter's [s]
  baro_std: 0.1              # barometer noise [m]
  accel_std: 1.0             # the altitude filter's process noise: vertical acceleration std, covering the attitude error [m/s^2]
  horizontal_filter: 1       # 1: x, y and their rates from a Kalman filter of GPS and accelerometer; 0: the GPS alone
  hf_ts: 0.02                # the horizontal filter's sample time [s]
  gps_ts: 0.2                # the GPS fix interval [s] (the GPS block's default)
  gps_pos_std: 2.5 / 1.1774  # GPS horizontal position noise, NEO-M8N [m]
  gps_vel_std: 0.05          # GPS velocity noise, NEO-M8N [m/s]
  hf_accel_std: 2.0          # the horizontal filter's process noise: acceleration std, covering the attitude error [m/s^2]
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
    diagram: quad_fl/controller.yaml
    params: {m: m, g: g, Ix: Ix, Iy: Iy, Iz: Iz, k: k, b: b, lx: lx, ly: ly, kd: kd,
             Omega_idle: Omega_idle, tc: tc, k1_x: k1_x, k2_x: k2_x, k1_y: k1_y, k2_y: k2_y,
             k1_z: k1_z, k2_z: k2_z, k1_phi: k1_phi, k2_phi: k2_phi, k1_theta: k1_theta,
             k2_theta: k2_theta, k1_psi: k1_psi, k2_psi: k2_psi, k_m: k_m,
             climb_rate_max: climb_rate_max, yaw_rate_max: yaw_rate_max, tilt_max: tilt_max,
             small_angle: small_angle}
    inputs: {left_x: joystick.left_x, left_y: joystick.left_y, right_x: joystick.right_x,
             right_y: joystick.right_y, position: position_in, velocity: velocity_in,
             angles: angles_in, rates: rates_in, omega: rotor_speeds}
  u:      {type: Demux, n: 4, inputs: [controller.u]}
  motor1: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: omega0, inputs: [u.out1]}
  motor2: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: -omega0, inputs: [u.out2]}
  motor3: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: omega0, inputs: [u.out3]}
  motor4: {type: ElectricMotor, Ms: Ms, Omega_idle: Omega_idle, tc: tc, initial: -omega0, inputs: [u.out4]}
  rotor_speeds: {type: Mux, n: 4, inputs: [motor1, motor2, motor3, motor4]}
  quad: {type: QuadcopterRigidBody, m: m, g: g, Ix: Ix, Iy: Iy, Iz: Iz, k: k, b: b, lx: lx, ly: ly,
         kd: kd, inputs: [rotor_speeds]}
  # -- the real sensors (defaults: ICM-20602, NEO-M8N, MS5611, HMC5883L)
  imu:  {type: IMU, seed: seed, inputs: [quad.rates, quad.specific_force]}
  gps:  {type: GPS, latency: gps_latency, seed: seed + 1, inputs: [quad.position, quad.velocity]}
  baro: {type: Barometer, sample_time: baro_ts, noise_std: baro_std, seed: seed + 2, inputs: [quad.position]}
  mag:  {type: Magnetometer, seed: seed + 3, inputs: [quad.quaternion]}
  # -- the estimators
  attitude: {type: AttitudeEstimator, kp: att_kp, ki: att_ki, use_magnetometer: true, sample_time: 1.0e-3,
             inputs: [imu.gyro, imu.accel, mag]}
  q_est: {type: Demux, n: 4, inputs: [attitude.quaternion]}
  f_est: {type: Demux, n: 3, inputs: [imu.accel]}
  # vertical acceleration in the world frame: (R(q) f)_z - g, R's third row from the estimate
  accel_z:
    type: Expression
    expression: "2 * (qx * qz - qw * qy) * fx + 2 * (qy * qz + qw * qx) * fy + (1 - 2 * (qx * qx + qy * qy)) * fz - g"
    inputs: {qw: q_est.out1, qx: q_est.out2, qy: q_est.out3, qz: q_est.out4, fx: f_est.out1, fy: f_est.out2,
             fz: f_est.out3}
  # altitude and climb rate: a Kalman filter on [z, vz] driven by accel_z, measuring the barometer
  altitude:
    type: KalmanFilter
    A: [[1.0, baro_ts], [0.0, 1.0]]
    B: [[baro_ts ** 2 / 2], [baro_ts]]
    C: [[1.0, 0.0]]
    Q: [[accel_std ** 2 * baro_ts ** 4 / 4, accel_std ** 2 * baro_ts ** 3 / 2],
        [accel_std ** 2 * baro_ts ** 3 / 2, accel_std ** 2 * baro_ts ** 2]]
    R: [[baro_std ** 2]]
    P0: [[1.0, 0.0], [0.0, 0.01]]
    sample_time: baro_ts
    inputs: {u: accel_z, y: baro}
  gps_pos: {type: Demux, n: 3, inputs: [gps.position]}
  gps_vel: {type: Demux, n: 3, inputs: [gps.velocity]}
  # horizontal acceleration in the world frame: the first two rows of R(q) f, from the estimate
  accel_x:
    type: Expression
    expression: "(1 - 2 * (qy * qy + qz * qz)) * fx + 2 * (qx * qy - qw * qz) * fy + 2 * (qx * qz + qw * qy) * fz"
    inputs: {qw: q_est.out1, qx: q_est.out2, qy: q_est.out3, qz: q_est.out4, fx: f_est.out1, fy: f_est.out2,
             fz: f_est.out3}
  accel_y:
    type: Expression
    expression: "2 * (qx * qy + qw * qz) * fx + (1 - 2 * (qx * qx + qz * qz)) * fy + 2 * (qy * qz - qw * qx) * fz"
    inputs: {qw: q_est.out1, qx: q_est.out2, qy: q_est.out3, qz: q_est.out4, fx: f_est.out1, fy: f_est.out2,
             fz: f_est.out3}
  accel_xy: {type: Mux, n: 2, inputs: [accel_x, accel_y]}
  gps_xy:   {type: Mux, n: 4, inputs: [gps_pos.out1, gps_pos.out2, gps_vel.out1, gps_vel.out2]}
  # x, y, vx, vy: a Kalman filter driven by accel_xy, measuring the GPS. It runs every hf_ts and
  # sees each held fix gps_ts / hf_ts times, so R is that many times the fix's variance (the
  # information of one fix); the fix's latency is not modelled.
  horizontal:
    type: KalmanFilter
    A: [[1.0, 0.0, hf_ts, 0.0], [0.0, 1.0, 0.0, hf_ts], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    B: [[hf_ts ** 2 / 2, 0.0], [0.0, hf_ts ** 2 / 2], [hf_ts, 0.0], [0.0, hf_ts]]
    C: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    Q: [[hf_accel_std ** 2 * hf_ts ** 4 / 4, 0.0, hf_accel_std ** 2 * hf_ts ** 3 / 2, 0.0],
        [0.0, hf_accel_std ** 2 * hf_ts ** 4 / 4, 0.0, hf_accel_std ** 2 * hf_ts ** 3 / 2],
        [hf_accel_std ** 2 * hf_ts ** 3 / 2, 0.0, hf_accel_std ** 2 * hf_ts ** 2, 0.0],
        [0.0, hf_accel_std ** 2 * hf_ts ** 3 / 2, 0.0, hf_accel_std ** 2 * hf_ts ** 2]]
    R: [[gps_pos_std ** 2 * gps_ts / hf_ts, 0.0, 0.0, 0.0], [0.0, gps_pos_std ** 2 * gps_ts / hf_ts, 0.0, 0.0],
        [0.0, 0.0, gps_vel_std ** 2 * gps_ts / hf_ts, 0.0], [0.0, 0.0, 0.0, gps_vel_std ** 2 * gps_ts / hf_ts]]
    P0: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.01, 0.0], [0.0, 0.0, 0.0, 0.01]]
    sample_time: hf_ts
    inputs: {u: accel_xy, y: gps_xy}
  hf_est: {type: Demux, n: 4, inputs: [horizontal.x]}
  hf_on:  {type: Constant, value: horizontal_filter}
  use_hf: {type: Compare, op: ">", constant: 0.5, inputs: [hf_on]}
  x_est:  {type: Switch, inputs: [hf_est.out1, use_hf, gps_pos.out1]}
  y_est:  {type: Switch, inputs: [hf_est.out2, use_hf, gps_pos.out2]}
  vx_est: {type: Switch, inputs: [hf_est.out3, use_hf, gps_vel.out1]}
  vy_est: {type: Switch, inputs: [hf_est.out4, use_hf, gps_vel.out2]}
  z_est:   {type: Demux, n: 2, inputs: [altitude.x]}
  position_est: {type: Mux, n: 3, inputs: [x_est, y_est, z_est.out1]}
  velocity_est: {type: Mux, n: 3, inputs: [vx_est, vy_est, z_est.out2]}
  # -- what the controller reads: the estimates, or the truth with use_estimates: 0
  estimates: {type: Constant, value: use_estimates}
  use_est:   {type: Compare, op: ">", constant: 0.5, inputs: [estimates]}
  position_in: {type: Switch, inputs: [position_est, use_est, quad.position]}
  velocity_in: {type: Switch, inputs: [velocity_est, use_est, quad.velocity]}
  angles_in:   {type: Switch, inputs: [attitude.angles, use_est, quad.angles]}
  rates_in:    {type: Switch, inputs: [imu.gyro, use_est, quad.rates]}
  pos: {type: Demux, n: 3, inputs: [quad.position]}
  vel: {type: Demux, n: 3, inputs: [quad.velocity]}
  ang: {type: Demux, n: 3, inputs: [quad.angles]}
  est_ang: {type: Demux, n: 3, inputs: [attitude.angles]}
  est_pos: {type: Demux, n: 3, inputs: [position_est]}
record:
  x: pos.out1
  y: pos.out2
  z: pos.out3
  phi: ang.out1
  theta: ang.out2
  psi: ang.out3
  x_est: est_pos.out1
  y_est: est_pos.out2
  z_est: est_pos.out3
  phi_est: est_ang.out1
  theta_est: est_ang.out2
  psi_est: est_ang.out3
  z_d: {signal: controller.z_d, unit: m}
  psi_d: {signal: controller.psi_d, unit: rad}
  phi_d: {signal: controller.phi_d, unit: rad}
  theta_d: {signal: controller.theta_d, unit: rad}
plots:                    # blockrun quad_fl_sensors.yaml --plot
  position:
    title: position, its estimate and the set point
    panels:
      - {signals: [z], commanded: [z_d], label: altitude z, unit: m}
      - {signals: [z_est], label: estimated altitude, unit: m}
      - {signals: [x, y, x_est, y_est], label: horizontal position, unit: m}
  attitude:
    title: attitude, its estimate and the desired angles
    panels:
      - {signals: [phi, theta, psi], commanded: [phi_d, theta_d, psi_d], label: true angles, unit: deg}
      - {signals: [phi_est, theta_est, psi_est], label: estimated angles, unit: deg}
  top_view:
    title: top view of the horizontal path
    kind: xy
    x: x
    y: y
    unit: m
