# expect: name 'bad name' may contain only
# line: 4
blockrun: 1
name: "bad name"
blocks:
  c: {type: Constant, value: 1.0}
