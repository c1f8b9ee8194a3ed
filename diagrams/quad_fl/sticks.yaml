# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: sticks
description: >
  The remote controller's stick mapping (section 4). Left stick: psi'_d = left_x yaw_rate_max
  and z'_d = left_y climb_rate_max, integrated to psi_d and z_d. Right stick: deflected gives
  phi_d = right_y tilt_max and theta_d = right_x tilt_max (phi'_d = theta'_d = 0); neutral
  selects position hold (see horizontal.yaml).
params: {climb_rate_max: 1.0, yaw_rate_max: deg(45), tilt_max: deg(30), z0: 0.0, psi0: 0.0}
blocks:
  left_x:    {type: Inport}
  left_y:    {type: Inport}
  right_x:   {type: Inport}
  right_y:   {type: Inport}
  psi_rate:  {type: Gain, gain: yaw_rate_max, inputs: [left_x]}
  z_rate:    {type: Gain, gain: climb_rate_max, inputs: [left_y]}
  psi_int:   {type: Integrator, initial: psi0, inputs: [psi_rate]}
  z_int:     {type: Integrator, initial: z0, inputs: [z_rate]}
  phi_cmd:   {type: Gain, gain: tilt_max, inputs: [right_y]}
  theta_cmd: {type: Gain, gain: tilt_max, inputs: [right_x]}
  rx_on:     {type: Compare, op: "!=", constant: 0.0, inputs: [right_x]}
  ry_on:     {type: Compare, op: "!=", constant: 0.0, inputs: [right_y]}
  right_on:  {type: Logic, op: or, inputs: [rx_on, ry_on]}
  zero:      {type: Constant, value: 0.0}
  psi_d:       {type: Outport, inputs: [psi_int]}
  psi_dot_d:   {type: Outport, inputs: [psi_rate]}
  z_d:         {type: Outport, inputs: [z_int]}
  z_dot_d:     {type: Outport, inputs: [z_rate]}
  phi_stick:   {type: Outport, inputs: [phi_cmd]}
  theta_stick: {type: Outport, inputs: [theta_cmd]}
  deflected:   {type: Outport, inputs: [right_on]}
  rate_zero:   {type: Outport, inputs: [zero]}
