# expect: 'time' is the name of the time column
# line: 8
blockrun: 1
blocks:
  c: {type: Constant, value: 1.0}
  x: {type: Integrator, inputs: [c]}
record:
  time: x
