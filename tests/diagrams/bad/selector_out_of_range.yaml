# expect: index 5 is out of range
# line: 7
blockrun: 1
name: selector_out_of_range
blocks:
  v: {type: Constant, value: [1.0, 2.0, 3.0]}
  s: {type: Selector, indices: 5, inputs: [v]}
