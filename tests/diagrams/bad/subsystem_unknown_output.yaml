# expect: subsystem 's' has no output or block 'yy'
# line: 9
# hint: did you mean 'y'
blockrun: 1
name: subsystem_unknown_output
blocks:
  c: {type: Constant, value: 1.0}
  s: {type: Subsystem, diagram: sub/gain_sub.yaml, inputs: [c]}
  g: {type: Gain, inputs: [s.yy]}
