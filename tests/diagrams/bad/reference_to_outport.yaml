# expect: 'o' is an Outport
# line: 8
blockrun: 1
name: reference_to_outport
blocks:
  c: {type: Constant, value: 1.0}
  o: {type: Outport, inputs: [c]}
  g: {type: Gain, gain: 2.0, inputs: [o]}
