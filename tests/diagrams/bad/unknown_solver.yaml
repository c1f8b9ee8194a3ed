# expect: unknown solver 'rk5'
# line: 6
# hint: did you mean 'rk4'
blockrun: 1
name: unknown_solver
simulation: {t_end: 1.0, dt: 1.0e-3, solver: rk5}
blocks:
  c: {type: Constant, value: 1.0}
