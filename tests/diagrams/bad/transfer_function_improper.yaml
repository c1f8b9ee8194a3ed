# expect: must be proper
# line: 7
blockrun: 1
name: transfer_function_improper
blocks:
  c: {type: Constant, value: 1.0}
  tf: {type: TransferFunction, num: [1.0, 2.0, 3.0], den: [1.0, 1.0], inputs: [c]}
