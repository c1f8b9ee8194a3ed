# expect: lower <= upper
# line: 7
blockrun: 1
name: saturation_lower_above_upper
blocks:
  c: {type: Constant, value: 1.0}
  sat: {type: Saturation, lower: 2.0, upper: 1.0, inputs: [c]}
