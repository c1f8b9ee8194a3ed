# yaml-language-server: $schema=../docs/diagram.schema.json
blockrun: 1
name: pid_first_order
description: >
  PID control of a first-order plant G(s) = K / (tau s + 1). The derivative term is
  filtered, Kd N s / (s + N), so the controller is proper.
params:
  K: 2.0            # plant gain [-]
  tau: 0.5          # plant time constant [s]
  Kp: 1.2
  Ki: 2.0           # [1/s]
  Kd: 0.05          # [s]
  N: 50.0           # derivative filter bandwidth [rad/s]
  r_step: 0.5       # time of the set-point step [s]
simulation: {t_end: 5.0, dt: 1.0e-3, solver: rk4}
blocks:
  r:      {type: Step, time: r_step, before: 0.0, after: 1.0}
  e:      {type: Sum, signs: "+-", inputs: [r, y]}
  p_term: {type: Gain, gain: Kp, inputs: [e]}
  i_int:  {type: Integrator, initial: 0.0, inputs: [e]}
  i_term: {type: Gain, gain: Ki, inputs: [i_int]}
  d_term: {type: TransferFunction, num: [Kd * N, 0], den: [1, N], inputs: [e]}
  u:      {type: Sum, signs: "+++", inputs: [p_term, i_term, d_term]}
  y:      {type: FirstOrderLag, time_constant: tau, gain: K, inputs: [u]}
record:
  r: r
  y: y
  u: u
  e: e
