# expect: unknown parameter 'gian' for a Gain block
# line: 10
# hint: did you mean 'gain'
blockrun: 1
name: unknown_block_param
blocks:
  c: {type: Constant, value: 1.0}
  g:
    type: Gain
    gian: 2.0
    inputs: [c]
