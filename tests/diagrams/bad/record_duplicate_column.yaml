# expect: record column 'g' appears twice
# line: 10
blockrun: 1
name: record_duplicate_column
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2.0, inputs: [c]}
record:
  - g
  - g
