# expect: a Constant block has no inputs
# line: 9
blockrun: 1
name: inputs_on_source
blocks:
  c:
    type: Constant
    value: 1.0
    inputs: [c]
