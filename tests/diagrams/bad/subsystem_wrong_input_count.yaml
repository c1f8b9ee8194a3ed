# expect: 2 inputs given, but a Subsystem block here has 1 (u)
# line: 7
blockrun: 1
name: subsystem_wrong_input_count
blocks:
  c: {type: Constant, value: 1.0}
  s: {type: Subsystem, diagram: sub/gain_sub.yaml, inputs: [c, c]}
