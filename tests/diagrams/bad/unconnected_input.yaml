# expect: input 'in' is not connected
# line: 7
blockrun: 1
name: unconnected_input
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2.0}
