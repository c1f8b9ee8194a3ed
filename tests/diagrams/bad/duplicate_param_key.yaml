# expect: duplicate key 'gain'
# line: 10
blockrun: 1
name: duplicate_param_key
blocks:
  c: {type: Constant, value: 1.0}
  g:
    type: Gain
    gain: 2.0
    gain: 3.0
    inputs: [c]
