# expect: block 'g' has no 'type'
# line: 7
blockrun: 1
name: block_without_type
blocks:
  c: {type: Constant, value: 1.0}
  g: {gain: 2.0, inputs: [c]}
