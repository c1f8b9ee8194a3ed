# expect: unknown name 'stepp'
# line: 8
blockrun: 1
name: dt_bad_expression
params:
  step: 1.0e-3
simulation:
  dt: 2 * stepp
blocks:
  c: {type: Constant, value: 1.0}
