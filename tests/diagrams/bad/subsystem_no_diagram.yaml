# expect: subsystem 's' needs 'diagram:'
# line: 7
blockrun: 1
name: subsystem_no_diagram
blocks:
  c: {type: Constant, value: 1.0}
  s: {type: Subsystem, inputs: [c]}
