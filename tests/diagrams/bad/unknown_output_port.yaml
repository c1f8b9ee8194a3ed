# expect: block 'c' (Constant) has no output 'outt'
# line: 8
# hint: did you mean 'c.out'
blockrun: 1
name: unknown_output_port
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2.0, inputs: [c.outt]}
