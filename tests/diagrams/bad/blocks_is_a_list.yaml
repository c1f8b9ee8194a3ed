# expect: 'blocks' must be a mapping
# line: 6
blockrun: 1
name: blocks_is_a_list
blocks:
  - {type: Constant, value: 1.0}
