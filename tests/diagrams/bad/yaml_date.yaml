# expect: YAML tag 'tag:yaml.org,2002:timestamp' is not allowed
# line: 6
# hint: quote
blockrun: 1
name: yaml_date
description: 2024-01-01
blocks:
  c: {type: Constant, value: 1.0}
