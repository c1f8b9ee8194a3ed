# expect: vector of 3
# line: 7
blockrun: 1
name: shape_mismatch_gain_vector
blocks:
  a: {type: Constant, value: [1.0, 2.0, 3.0]}
  g: {type: Gain, gain: [1.0, 2.0], inputs: [a]}
