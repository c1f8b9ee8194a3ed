# expect: input 'in' is not connected
# file: sub/unconnected_outport.yaml
# line: 6
blockrun: 1
name: subsystem_outport_unconnected
blocks:
  c: {type: Constant, value: 1.0}
  s: {type: Subsystem, diagram: sub/unconnected_outport.yaml, inputs: [c]}
