# expect: block name 'a.b' must be an identifier
# line: 6
blockrun: 1
name: block_name_dot
blocks:
  a.b: {type: Constant, value: 1.0}
