# yaml-language-server: $schema=../docs/diagram.schema.json
blockrun: 1
name: sampled_pi
description: >
  A discrete PI controller sampled every Ts drives a continuous first-order plant
  (mixed discrete/continuous). The measurement is sampled by a zero-order hold,
  the integral is a forward-Euler DiscreteIntegrator, and the control signal holds
  between samples.
params:
  K: 1.0            # plant gain [-]
  tau: 0.8          # plant time constant [s]
  Ts: 0.05          # controller sample time [s]
  Kp: 1.5
  Ki: 3.0           # [1/s]
simulation: {t_end: 4.0, dt: 1.0e-3, solver: rk4}
blocks:
  r:     {type: Constant, value: 1.0}
  y_s:   {type: ZeroOrderHold, sample_time: Ts, inputs: [y]}
  e:     {type: Sum, signs: "+-", inputs: [r, y_s]}
  acc:   {type: DiscreteIntegrator, sample_time: Ts, gain: Ki, inputs: [e]}
  p:     {type: Gain, gain: Kp, inputs: [e]}
  u_c:   {type: Sum, signs: "++", inputs: [p, acc]}
  u:     {type: ZeroOrderHold, sample_time: Ts, inputs: [u_c]}
  y:     {type: FirstOrderLag, time_constant: tau, gain: K, inputs: [u]}
record:
  y: y
  y_sampled: y_s
  u: u
