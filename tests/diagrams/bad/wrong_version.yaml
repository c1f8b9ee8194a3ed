# expect: unsupported format version 2
# line: 3
blockrun: 2
name: wrong_version
blocks:
  c: {type: Constant, value: 1.0}
