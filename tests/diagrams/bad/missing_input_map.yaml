# expect: input 'in2' is not connected
# line: 10
blockrun: 1
name: missing_input_map
blocks:
  c: {type: Constant, value: 1.0}
  s:
    type: Sum
    signs: "+-"
    inputs: {in1: c}
