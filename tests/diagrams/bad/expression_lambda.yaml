# expect: parameter 'gain' of Gain
# line: 7
blockrun: 1
name: expression_lambda
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: "(lambda: 1)()", inputs: [c]}
