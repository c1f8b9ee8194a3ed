# expect: unknown input port 'inn' on a Gain block
# line: 11
# hint: did you mean 'in'
blockrun: 1
name: unknown_input_port
blocks:
  c: {type: Constant, value: 1.0}
  g:
    type: Gain
    inputs:
      inn: c
