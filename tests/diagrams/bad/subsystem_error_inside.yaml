# expect: unknown block type 'Gian'
# file: sub/broken_sub.yaml
# line: 6
blockrun: 1
name: subsystem_error_inside
blocks:
  c: {type: Constant, value: 1.0}
  s: {type: Subsystem, diagram: sub/broken_sub.yaml, inputs: [c]}
