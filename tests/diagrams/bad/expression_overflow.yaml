# expect: overflow
# line: 7
blockrun: 1
name: expression_overflow
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: "10**400", inputs: [c]}
