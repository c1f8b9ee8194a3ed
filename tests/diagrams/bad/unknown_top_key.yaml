# expect: unknown key 'blokcs'
# line: 6
# hint: did you mean 'blocks'
blockrun: 1
name: unknown_top_key
blokcs:
  c: {type: Constant, value: 1.0}
