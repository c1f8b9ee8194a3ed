# expect: vector of 3
# expect: vector of 2
# line: 14
blockrun: 1
name: shape_mismatch_sum
blocks:
  a: {type: Constant, value: [1.0, 2.0, 3.0]}
  b: {type: Constant, value: [1.0, 2.0]}
  s:
    type: Sum
    signs: "+-"
    inputs:
      - a
      - b
