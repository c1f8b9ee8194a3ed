# expect: input 'in2' expects bool
# expect: is float
# line: 10
blockrun: 1
name: type_mismatch_float_into_logic
blocks:
  c: {type: Constant, value: 1.0}
  cmp: {type: Compare, op: ">", constant: 0.5, inputs: [c]}
  l: {type: Logic, op: and, inputs: {in1: cmp,
                                      in2: c}}
