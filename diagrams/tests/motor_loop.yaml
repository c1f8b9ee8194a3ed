# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: motor_loop
description: >
  Test diagram of the rotor speed loop alone: the flagship's voltage law (eq. 18,
  ../quad_fl/voltages.yaml) drives one ElectricMotor (eq. 8). Together they give
  dOmega/dt = k_m (Omega* - Omega): a step in Omega* of size step at t_step is followed with
  time constant 1/k_m, Omega(t_step + 1/k_m) = omega0 + (1 - 1/e) step.
params:
  Omega_idle: rpm(3246)
  tc: 0.1
  k_m: 200.0
  omega0: 248.4      # initial speed and Omega* before the step [rad/s]
  step: 10.0         # size of the step in Omega* [rad/s]
  t_step: 0.01       # time of the step [s]
simulation: {t_end: 0.05, dt: 1.0e-5, solver: rk4}
blocks:
  omega_star: {type: Step, time: t_step, before: omega0, after: omega0 + step}
  voltages:
    type: Subsystem
    diagram: ../quad_fl/voltages.yaml
    params: {tc: tc, k_m: k_m, Omega_idle: Omega_idle}
    inputs: {omega: motor, omega_star: omega_star}
  motor: {type: ElectricMotor, Omega_idle: Omega_idle, tc: tc, initial: omega0, inputs: [voltages.u]}
record:
  omega_star: omega_star
  omega: motor
  u: voltages.u
