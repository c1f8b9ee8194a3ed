# expect: subsystem file 'sub/does_not_exist.yaml' not found
# line: 9
blockrun: 1
name: missing_subsystem_file
blocks:
  c: {type: Constant, value: 1.0}
  s:
    type: Subsystem
    diagram: sub/does_not_exist.yaml
    inputs: [c]
