# expect: invalid YAML
# line: 6
blockrun: 1
name: yaml_syntax
blocks:
  c: {type: Constant, value: [1, 2}
