# a subsystem with an error of its own, reported at its own file and line
blockrun: 1
name: broken_sub
blocks:
  u: {type: Inport}
  g: {type: Gian, inputs: [u]}
  y: {type: Outport, inputs: [g]}
