# expect: str constants are not allowed
# line: 6
blockrun: 1
name: expression_string_constant
params:
  w: "'abc'"
blocks:
  c: {type: Constant, value: w}
