# expect: 'c.out.x' has too many parts
# line: 7
blockrun: 1
name: reference_too_many_parts
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2.0, inputs: [c.out.x]}
