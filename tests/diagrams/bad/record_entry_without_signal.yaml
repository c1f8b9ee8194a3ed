# expect: record column 'x' has no 'signal'
# line: 8
blockrun: 1
blocks:
  c: {type: Constant, value: 1.0}
  x: {type: Integrator, inputs: [c]}
record:
  x: {unit: m}
