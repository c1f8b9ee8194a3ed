# expect: divide by zero
# line: 7
blockrun: 1
name: param_division_by_zero
params:
  w: 2.0
  k: w / (w - 2)
blocks:
  c: {type: Constant, value: k}
