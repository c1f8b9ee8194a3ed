# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: attitude
description: >
  Attitude control by feedback linearization, eq. (11):
  tau_phi*   = (Iz - Iy) theta' psi' + Ix (k1_phi (phi_d - phi) + k2_phi (phi'_d - phi')),
  tau_theta* = (Ix - Iz) phi' psi'   + Iy (k1_theta (theta_d - theta) + k2_theta (theta'_d - theta')),
  tau_psi*   = (Iy - Ix) phi' theta' + Iz (k1_psi (psi_d - psi) + k2_psi (psi'_d - psi')).
  phi is the angle about X_B, theta about Y_B (the paper calls them pitch and roll).
params: {Ix: 0.078, Iy: 0.078, Iz: 0.1367, k1_phi: 12.0, k2_phi: 4.0, k1_theta: 12.0, k2_theta: 4.0,
         k1_psi: 1.0, k2_psi: 5.0}
blocks:
  phi:         {type: Inport}
  theta:       {type: Inport}
  psi:         {type: Inport}
  phi_dot:     {type: Inport}
  theta_dot:   {type: Inport}
  psi_dot:     {type: Inport}
  phi_d:       {type: Inport}
  theta_d:     {type: Inport}
  psi_d:       {type: Inport}
  phi_dot_d:   {type: Inport}
  theta_dot_d: {type: Inport}
  psi_dot_d:   {type: Inport}
  # phi
  e_phi:       {type: Sum, signs: "+-", inputs: [phi_d, phi]}
  e_rphi:      {type: Sum, signs: "+-", inputs: [phi_dot_d, phi_dot]}
  p_phi:       {type: Gain, gain: k1_phi, inputs: [e_phi]}
  d_phi:       {type: Gain, gain: k2_phi, inputs: [e_rphi]}
  v_phi:       {type: Sum, signs: "++", inputs: [p_phi, d_phi]}
  i_phi:       {type: Gain, gain: Ix, inputs: [v_phi]}
  rr_phi:      {type: Product, ops: "**", inputs: [theta_dot, psi_dot]}
  gy_phi:      {type: Gain, gain: Iz - Iy, inputs: [rr_phi]}
  tau_phi_s:   {type: Sum, signs: "++", inputs: [gy_phi, i_phi]}         # eq. (11), first line
  # theta
  e_theta:     {type: Sum, signs: "+-", inputs: [theta_d, theta]}
  e_rtheta:    {type: Sum, signs: "+-", inputs: [theta_dot_d, theta_dot]}
  p_theta:     {type: Gain, gain: k1_theta, inputs: [e_theta]}
  d_theta:     {type: Gain, gain: k2_theta, inputs: [e_rtheta]}
  v_theta:     {type: Sum, signs: "++", inputs: [p_theta, d_theta]}
  i_theta:     {type: Gain, gain: Iy, inputs: [v_theta]}
  rr_theta:    {type: Product, ops: "**", inputs: [phi_dot, psi_dot]}
  gy_theta:    {type: Gain, gain: Ix - Iz, inputs: [rr_theta]}
  tau_theta_s: {type: Sum, signs: "++", inputs: [gy_theta, i_theta]}     # eq. (11), second line
  # psi
  e_psi:       {type: Sum, signs: "+-", inputs: [psi_d, psi]}
  e_rpsi:      {type: Sum, signs: "+-", inputs: [psi_dot_d, psi_dot]}
  p_psi:       {type: Gain, gain: k1_psi, inputs: [e_psi]}
  d_psi:       {type: Gain, gain: k2_psi, inputs: [e_rpsi]}
  v_psi:       {type: Sum, signs: "++", inputs: [p_psi, d_psi]}
  i_psi:       {type: Gain, gain: Iz, inputs: [v_psi]}
  rr_psi:      {type: Product, ops: "**", inputs: [phi_dot, theta_dot]}
  gy_psi:      {type: Gain, gain: Iy - Ix, inputs: [rr_psi]}
  tau_psi_s:   {type: Sum, signs: "++", inputs: [gy_psi, i_psi]}         # eq. (11), third line
  tau_phi:     {type: Outport, inputs: [tau_phi_s]}
  tau_theta:   {type: Outport, inputs: [tau_theta_s]}
  tau_psi:     {type: Outport, inputs: [tau_psi_s]}
