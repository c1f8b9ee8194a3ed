# a subsystem whose Outport has no input
blockrun: 1
name: unconnected_outport
blocks:
  u: {type: Inport}
  y: {type: Outport}
