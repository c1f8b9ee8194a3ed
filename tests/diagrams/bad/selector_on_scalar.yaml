# expect: expected a vector to select from
# line: 7
blockrun: 1
name: selector_on_scalar
blocks:
  c: {type: Constant, value: 1.0}
  s: {type: Selector, indices: 0, inputs: [c]}
