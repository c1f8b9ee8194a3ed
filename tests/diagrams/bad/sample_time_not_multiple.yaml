# expect: sample time 0.0015 s is not a whole multiple
# line: 10
blockrun: 1
name: sample_time_not_multiple
simulation: {t_end: 1.0, dt: 1.0e-3}
blocks:
  c: {type: Constant, value: 1.0}
  z:
    type: UnitDelay
    sample_time: 0.0015
    inputs: [c]
