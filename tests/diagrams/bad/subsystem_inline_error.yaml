# expect: unknown name 'kk'
# line: 13
blockrun: 1
name: subsystem_inline_error
blocks:
  c: {type: Constant, value: 1.0}
  s:
    type: Subsystem
    diagram:
      blockrun: 1
      blocks:
        u: {type: Inport}
        g: {type: Gain, gain: 2 * kk, inputs: [u]}
        y: {type: Outport, inputs: [g]}
    inputs: [c]
