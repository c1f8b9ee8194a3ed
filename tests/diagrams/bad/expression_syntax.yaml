# expect: parameter 'gain'
# line: 7
blockrun: 1
name: expression_syntax
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: "2 * (3 +", inputs: [c]}
