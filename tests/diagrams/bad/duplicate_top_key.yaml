# expect: duplicate key 'name'
# line: 5
blockrun: 1
name: duplicate_top_key
name: again
blocks:
  c: {type: Constant, value: 1.0}
