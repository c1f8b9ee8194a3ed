# expect: parameter 'gain'
# line: 8
blockrun: 1
name: param_wrong_type
blocks:
  c: {type: Constant, value: 1.0}
  g:
    gain: "abc def"
    type: Gain
    inputs: [c]
