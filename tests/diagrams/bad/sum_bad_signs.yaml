# expect: signs must be a non-empty string of '+' and '-'
# line: 9
blockrun: 1
name: sum_bad_signs
blocks:
  c: {type: Constant, value: 1.0}
  s:
    type: Sum
    signs: "+*"
    inputs: [c, c]
