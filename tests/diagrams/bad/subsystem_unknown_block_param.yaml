# expect: unknown parameter 'gain' for a Subsystem block
# line: 9
blockrun: 1
name: subsystem_unknown_block_param
blocks:
  c: {type: Constant, value: 1.0}
  s:
    diagram: sub/gain_sub.yaml
    gain: 3.0
    type: Subsystem
    inputs: [c]
