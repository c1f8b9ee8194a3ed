# expect: may not start with '_'
# line: 6
blockrun: 1
name: param_name_underscore
params:
  _hidden: 1.0
blocks:
  c: {type: Constant, value: 1.0}
