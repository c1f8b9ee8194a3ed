# expect: dt must be positive
# line: 6
blockrun: 1
name: negative_dt
simulation:
  dt: -1.0e-3
  t_end: 1.0
blocks:
  c: {type: Constant, value: 1.0}
