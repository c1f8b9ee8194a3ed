# expect: 'inputs' must be a list of signals or a mapping
# line: 7
blockrun: 1
name: inputs_wrong_kind
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, inputs: 3}
