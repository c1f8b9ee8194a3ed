# expect: param 'flag' must be a number, an expression or a list
# line: 6
blockrun: 1
name: param_boolean_value
params:
  flag: {a: 1}
blocks:
  c: {type: Constant, value: 1.0}
