blockrun: 1
name: gain_sub
params:
  k: 2.0
blocks:
  u: {type: Inport}
  g: {type: Gain, gain: k, inputs: [u]}
  y: {type: Outport, inputs: [g]}
