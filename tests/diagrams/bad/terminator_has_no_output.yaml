# expect: block 't' (Terminator) has no outputs
# line: 8
blockrun: 1
name: terminator_has_no_output
blocks:
  c: {type: Constant, value: 1.0}
  t: {type: Terminator, inputs: [c]}
  g: {type: Gain, inputs: [t]}
