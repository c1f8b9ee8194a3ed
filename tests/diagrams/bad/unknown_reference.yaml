# expect: unknown block 'cc'
# line: 12
# hint: did you mean 'c'
blockrun: 1
name: unknown_reference
blocks:
  c: {type: Constant, value: 1.0}
  g:
    type: Gain
    gain: 2.0
    inputs:
      - cc
