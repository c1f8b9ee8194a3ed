# yaml-language-server: $schema=../docs/diagram.schema.json
blockrun: 1
name: cart
description: >
  A cart of mass m with viscous friction c, pushed by a force the host sets every step
  (an Inport): m v' = F - c v, x' = v. Used by docs/embedding.md.
params:
  m: 2.0      # [kg]
  c: 0.5      # [N s/m]
simulation: {t_end: 10.0, dt: 1.0e-2, solver: rk4}
blocks:
  force:    {type: Inport, value: 0.0}
  friction: {type: Gain, gain: -c, inputs: [v]}
  net:      {type: Sum, signs: "++", inputs: [force, friction]}
  accel:    {type: Gain, gain: 1 / m, inputs: [net]}
  v:        {type: Integrator, initial: 0.0, inputs: [accel]}
  x:        {type: Integrator, initial: 0.0, inputs: [v]}
  position: {type: Outport, inputs: [x]}
  velocity: {type: Outport, inputs: [v]}
record:
  x: x
  v: v
  force: force
