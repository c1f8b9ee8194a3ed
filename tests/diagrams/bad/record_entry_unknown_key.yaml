# expect: record column 'x': unknown key 'units'
# line: 9
# hint: {signal: <signal>, unit: <unit>}
blockrun: 1
blocks:
  c: {type: Constant, value: 1.0}
  x: {type: Integrator, inputs: [c]}
record:
  x: {signal: x, units: m}
