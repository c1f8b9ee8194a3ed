# expect: duplicate key 'g'
# line: 8
blockrun: 1
name: duplicate_block_name
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2.0, inputs: [c]}
  g: {type: Gain, gain: 3.0, inputs: [c]}
