# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: horizontal
description: >
  Horizontal motion control, eqs. (13), (15), (16), and the right stick's two modes.
  Stick deflected: phi_d = right_y tilt_max, theta_d = right_x tilt_max. Stick neutral:
  position hold, x_d and y_d latched where the stick was released (initially x0, y0),
  x'_d = y'_d = 0, a1* = k1_x (x_d - x) - k2_x x', a2* = k1_y (y_d - y) - k2_y y' (eq. 16) and
  theta* = atan(((a1* + kd~|r'|x') c_psi + (a2* + kd~|r'|y') s_psi) / (a3* + g + kd~|r'|z'))   (13),
  phi* = asin(((a1* + kd~|r'|x') s_psi - (a2* + kd~|r'|y') c_psi) / |a~|)                    (15),
  kd~ = kd / m. Both modes are limited to |phi_d|, |theta_d| <= tilt_max. With small_angle = 1,
  atan u ~ u and asin u ~ u, the paper's approximation.
params: {m: 5.0, g: 9.8, kd: 0.1536, k1_x: 0.05, k2_x: 0.75, k1_y: 0.05, k2_y: 0.75,
         tilt_max: deg(30), small_angle: 0, x0: 0.0, y0: 0.0}
blocks:
  x:           {type: Inport}
  y:           {type: Inport}
  vx:          {type: Inport}
  vy:          {type: Inport}
  vz:          {type: Inport}
  psi:         {type: Inport}
  a3:          {type: Inport}          # a3* from the vertical controller
  speed:       {type: Inport}          # |r'| [m/s]
  deflected:   {type: Inport, dtype: bool}
  phi_stick:   {type: Inport}
  theta_stick: {type: Inport}
  # position hold set points, eq. (16) with x'_d = y'_d = 0
  x_d:      {type: TrackHold, initial: x0, inputs: [x, deflected]}
  y_d:      {type: TrackHold, initial: y0, inputs: [y, deflected]}
  e_x:      {type: Sum, signs: "+-", inputs: [x_d, x]}
  e_y:      {type: Sum, signs: "+-", inputs: [y_d, y]}
  p_x:      {type: Gain, gain: k1_x, inputs: [e_x]}
  p_y:      {type: Gain, gain: k1_y, inputs: [e_y]}
  d_x:      {type: Gain, gain: -k2_x, inputs: [vx]}
  d_y:      {type: Gain, gain: -k2_y, inputs: [vy]}
  a1:       {type: Sum, signs: "++", inputs: [p_x, d_x]}               # eq. (16)
  a2:       {type: Sum, signs: "++", inputs: [p_y, d_y]}
  # a~ = a* + (0, 0, g) + kd~ |r'| r'
  v_vx:     {type: Product, ops: "**", inputs: [speed, vx]}
  v_vy:     {type: Product, ops: "**", inputs: [speed, vy]}
  v_vz:     {type: Product, ops: "**", inputs: [speed, vz]}
  dr_x:     {type: Gain, gain: kd / m, inputs: [v_vx]}
  dr_y:     {type: Gain, gain: kd / m, inputs: [v_vy]}
  dr_z:     {type: Gain, gain: kd / m, inputs: [v_vz]}
  at_x:     {type: Sum, signs: "++", inputs: [a1, dr_x]}
  at_y:     {type: Sum, signs: "++", inputs: [a2, dr_y]}
  a3_g:     {type: Bias, bias: g, inputs: [a3]}
  at_z:     {type: Sum, signs: "++", inputs: [a3_g, dr_z]}
  c_psi:    {type: Cos, inputs: [psi]}
  s_psi:    {type: Sin, inputs: [psi]}
  # eq. (13)
  x_c:      {type: Product, ops: "**", inputs: [at_x, c_psi]}
  y_s:      {type: Product, ops: "**", inputs: [at_y, s_psi]}
  n13:      {type: Sum, signs: "++", inputs: [x_c, y_s]}
  u13:      {type: Product, ops: "*/", inputs: [n13, at_z]}
  theta_ex: {type: Atan, inputs: [u13]}
  # eq. (15)
  x_s:      {type: Product, ops: "**", inputs: [at_x, s_psi]}
  y_c:      {type: Product, ops: "**", inputs: [at_y, c_psi]}
  n15:      {type: Sum, signs: "+-", inputs: [x_s, y_c]}
  at_vec:   {type: Mux, n: 3, inputs: [at_x, at_y, at_z]}
  at_norm:  {type: Norm, inputs: [at_vec]}
  u15:      {type: Product, ops: "*/", inputs: [n15, at_norm]}
  phi_ex:   {type: Asin, inputs: [u15]}
  # exact trig, or the paper's small-angle approximation
  approx:   {type: Constant, value: small_angle}
  use_approx: {type: Compare, op: ">", constant: 0.5, inputs: [approx]}
  theta_h:  {type: Switch, inputs: [u13, use_approx, theta_ex]}
  phi_h:    {type: Switch, inputs: [u15, use_approx, phi_ex]}
  # right stick deflected: angles from the stick; neutral: position hold
  theta_c:  {type: Switch, inputs: {on_true: theta_stick, condition: deflected, on_false: theta_h}}
  phi_c:    {type: Switch, inputs: {on_true: phi_stick, condition: deflected, on_false: phi_h}}
  theta_l:  {type: Saturation, lower: -tilt_max, upper: tilt_max, inputs: [theta_c]}
  phi_l:    {type: Saturation, lower: -tilt_max, upper: tilt_max, inputs: [phi_c]}
  phi_d:    {type: Outport, inputs: [phi_l]}
  theta_d:  {type: Outport, inputs: [theta_l]}
