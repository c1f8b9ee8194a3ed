# expect: not a file
# line: 9
blockrun: 1
name: subsystem_diagram_is_directory
blocks:
  c: {type: Constant, value: 1.0}
  s:
    type: Subsystem
    diagram: sub
    inputs: [c]
