# expect: expected a number, got a boolean
# line: 7
blockrun: 1
name: param_boolean_for_number
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: true, inputs: [c]}
