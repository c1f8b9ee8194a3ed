# expect: YAML tag '!block' is not allowed
# line: 6
blockrun: 1
name: custom_tag_on_mapping
blocks:
  c: !block {type: Constant, value: 1.0}
