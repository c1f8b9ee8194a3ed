# expect: t_end must be >= 0
# line: 5
blockrun: 1
name: negative_t_end
simulation: {dt: 1.0e-3, t_end: -1.0}
blocks:
  c: {type: Constant, value: 1.0}
