# expect: 'unit' must be a short text
# line: 8
blockrun: 1
blocks:
  c: {type: Constant, value: 1.0}
  x: {type: Integrator, inputs: [c]}
record:
  x: {signal: x, unit: 3}
