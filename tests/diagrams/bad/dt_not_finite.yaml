# expect: simulation.dt must be a finite number
# line: 5
blockrun: 1
name: dt_not_finite
simulation: {dt: .nan}
blocks:
  c: {type: Constant, value: 1.0}
