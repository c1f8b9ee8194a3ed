# expect: attribute access
# line: 6
blockrun: 1
name: expression_attribute
params:
  w: pi.real
blocks:
  c: {type: Constant, value: w}
