# expect: 2 inputs given
# line: 10
blockrun: 1
name: too_many_inputs
blocks:
  c: {type: Constant, value: 1.0}
  g:
    type: Gain
    gain: 2.0
    inputs: [c, c]
