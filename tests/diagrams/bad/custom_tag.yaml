# expect: YAML tag '!foo' is not allowed
# line: 6
blockrun: 1
name: custom_tag
blocks:
  c: {type: Constant, value: !foo 1.0}
