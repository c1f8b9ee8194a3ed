# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: rotors
description: >
  Required rotor speeds from thrust and torques, eq. (9): the radicands are the
  columns of eq. (9) times T*, tau_phi*, tau_theta*, tau_psi*; negative radicands (T* < 0,
  e.g. a descent command faster than g / k2_z) are clipped to zero by the visible
  Saturation `clip`; rotors 1 and 3 spin positive, 2 and 4 negative (ERRATA 4).
params: {k: 1.9851e-4, b: 7.436e-6, lx: 0.2, ly: 0.25}
blocks:
  thrust:    {type: Inport}
  tau_phi:   {type: Inport}
  tau_theta: {type: Inport}
  tau_psi:   {type: Inport}
  c_t:       {type: Gain, gain: [1/(4*k), 1/(4*k), 1/(4*k), 1/(4*k)], inputs: [thrust]}
  c_phi:     {type: Gain, gain: [1/(4*k*ly), 1/(4*k*ly), -1/(4*k*ly), -1/(4*k*ly)], inputs: [tau_phi]}
  c_theta:   {type: Gain, gain: [-1/(4*k*lx), 1/(4*k*lx), 1/(4*k*lx), -1/(4*k*lx)], inputs: [tau_theta]}
  c_psi:     {type: Gain, gain: [-1/(4*b), 1/(4*b), -1/(4*b), 1/(4*b)], inputs: [tau_psi]}
  radicands: {type: Sum, signs: "++++", inputs: [c_t, c_phi, c_theta, c_psi]}
  clip:      {type: Saturation, lower: 0.0, upper: inf, inputs: [radicands]}
  root:      {type: Sqrt, inputs: [clip]}
  spin:      {type: Gain, gain: [1, -1, 1, -1], inputs: [root]}             # eq. (9)
  omega_star: {type: Outport, inputs: [spin]}
  radicand:  {type: Outport, inputs: [radicands]}
