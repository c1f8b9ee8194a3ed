# expect: block 'c' must be a mapping
# line: 6
blockrun: 1
name: block_is_empty
blocks:
  c:
  g: {type: Gain, inputs: [c]}
