# expect: sin() takes 1 argument, got 2
# line: 9
blockrun: 1
name: expression_wrong_arity
blocks:
  c: {type: Constant, value: 1.0}
  g:
    type: Gain
    gain: sin(1, 2)
    inputs: [c]
