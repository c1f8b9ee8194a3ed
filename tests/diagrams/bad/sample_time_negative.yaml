# expect: sample_time
# line: 7
blockrun: 1
name: sample_time_negative
blocks:
  c: {type: Constant, value: 1.0}
  z: {type: UnitDelay, sample_time: -0.5, inputs: [c]}
