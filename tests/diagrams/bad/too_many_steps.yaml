# expect: steps, more than 2,000,000,000
# hint: --limit steps=N
# line: 6
blockrun: 1
name: too_many_steps
simulation: {dt: 1.0e-9, t_end: 1.0e6}
blocks:
  c: {type: Constant, value: 1.0}
