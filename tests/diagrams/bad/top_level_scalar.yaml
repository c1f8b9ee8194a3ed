# expect: a diagram must be a mapping
# line: 3
just a string
