# expect: parameter 'indices
# expect: of Selector
# reject: function-before
# reject: _evaluate
# line: 12
blockrun: 1
name: selector_fractional_index
blocks:
  v: {type: Constant, value: [1.0, 2.0, 3.0]}
  s:
    type: Selector
    indices: [0, 1.5]
    inputs: [v]
