# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: vertical
description: >
  Vertical motion control by feedback linearization, eq. (10):
  T* = (m (g + a3*) + kd |r'| z') / (cos(theta) cos(phi)),
  a3* = k1_z (z_d - z) + k2_z (z'_d - z')   (eq. 16, third line).
params: {m: 5.0, g: 9.8, kd: 0.1536, k1_z: 2.0, k2_z: 10.0}
blocks:
  z:       {type: Inport}
  vz:      {type: Inport}
  z_d:     {type: Inport}
  z_dot_d: {type: Inport}
  speed:   {type: Inport}          # |r'|, the norm of the velocity [m/s]
  phi:     {type: Inport}
  theta:   {type: Inport}
  e_z:     {type: Sum, signs: "+-", inputs: [z_d, z]}
  e_vz:    {type: Sum, signs: "+-", inputs: [z_dot_d, vz]}
  p_z:     {type: Gain, gain: k1_z, inputs: [e_z]}
  d_z:     {type: Gain, gain: k2_z, inputs: [e_vz]}
  a3:      {type: Sum, signs: "++", inputs: [p_z, d_z]}                   # eq. (16)
  g_a3:    {type: Bias, bias: g, inputs: [a3]}
  weight:  {type: Gain, gain: m, inputs: [g_a3]}                          # m (g + a3*)
  v_vz:    {type: Product, ops: "**", inputs: [speed, vz]}
  drag:    {type: Gain, gain: kd, inputs: [v_vz]}                         # kd |r'| z'
  num:     {type: Sum, signs: "++", inputs: [weight, drag]}
  c_phi:   {type: Cos, inputs: [phi]}
  c_theta: {type: Cos, inputs: [theta]}
  t_star:  {type: Product, ops: "*//", inputs: [num, c_theta, c_phi]}     # eq. (10)
  thrust:  {type: Outport, inputs: [t_star]}
  a3_star: {type: Outport, inputs: [a3]}
