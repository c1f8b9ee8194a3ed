# expect: parameter 'gain'
# line: 7
blockrun: 1
name: expression_import
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: "__import__('os').system('echo PWNED-BY-EXPR')", inputs: [c]}
