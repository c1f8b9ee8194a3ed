# yaml-language-server: $schema=../docs/diagram.schema.json
blockrun: 1
name: mass_spring
description: Damped oscillator  x'' + 2 zeta w x' + w^2 x = 0
params:
  w: 2.0
  zeta: 0.1
  c: 2 * zeta * w
simulation: {t_end: 10.0, dt: 1.0e-3, solver: rk4}
blocks:
  x:   {type: Integrator, initial: 1.0, inputs: [v]}
  v:   {type: Integrator, initial: 0.0, inputs: [acc]}
  kx:  {type: Gain, gain: -w**2, inputs: [x]}
  kv:  {type: Gain, gain: -c, inputs: [v]}
  acc: {type: Sum, signs: "++", inputs: [kx, kv]}
record:
  x: x
  v: v.out
