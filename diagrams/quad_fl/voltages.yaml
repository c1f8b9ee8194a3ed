# yaml-language-server: $schema=../../docs/diagram.schema.json
blockrun: 1
name: voltages
description: >
  Motor voltages by feedback linearization of eq. (8), eq. (18):
  U_i = ((1 - tc k_m) Omega_i + tc k_m Omega_i*) / Omega_idle, for the four motors at once
  (vectors of 4). Omega_i is the speed the motor reports.
params: {tc: 0.1, k_m: 200.0, Omega_idle: rpm(3246)}
blocks:
  omega:      {type: Inport}
  omega_star: {type: Inport}
  fb:         {type: Gain, gain: (1 - tc * k_m) / Omega_idle, inputs: [omega]}
  ff:         {type: Gain, gain: tc * k_m / Omega_idle, inputs: [omega_star]}
  u_sum:      {type: Sum, signs: "++", inputs: [fb, ff]}                # eq. (18)
  u:          {type: Outport, inputs: [u_sum]}
