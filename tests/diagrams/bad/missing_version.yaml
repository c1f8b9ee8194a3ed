# expect: missing 'blockrun: 1'
# line: 3
name: missing_version
blocks:
  c: {type: Constant, value: 1.0}
