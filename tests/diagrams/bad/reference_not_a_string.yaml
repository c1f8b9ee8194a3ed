# expect: must be a signal reference
# line: 7
blockrun: 1
name: reference_not_a_string
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2.0, inputs: [3.5]}
