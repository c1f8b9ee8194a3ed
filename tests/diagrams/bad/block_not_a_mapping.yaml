# expect: block 'c' must be a mapping
# line: 6
blockrun: 1
name: block_not_a_mapping
blocks:
  c: Constant
