# expect: input 'in' expects float
# expect: is bool
# line: 13
blockrun: 1
name: type_mismatch_bool_into_float
blocks:
  c: {type: Constant, value: 1.0}
  cmp: {type: Compare, op: ">", constant: 0.5, inputs: [c]}
  g:
    type: Gain
    gain: 2.0
    inputs:
      - cmp
