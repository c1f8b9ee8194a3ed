# expect: block 'd' has several outputs (out1, out2)
# line: 8
blockrun: 1
name: ambiguous_multi_output
blocks:
  v: {type: Constant, value: [1.0, 2.0]}
  d: {type: Demux, inputs: [v]}
  g: {type: Gain, gain: 2.0, inputs: [d]}
