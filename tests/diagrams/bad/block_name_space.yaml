# expect: block name 'my block' must be an identifier
# line: 6
blockrun: 1
name: block_name_space
blocks:
  my block: {type: Constant, value: 1.0}
