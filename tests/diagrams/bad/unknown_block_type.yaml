# expect: unknown block type 'Gian'
# line: 8
# hint: did you mean 'Gain'
blockrun: 1
name: unknown_block_type
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gian, gain: 2.0, inputs: [c]}
