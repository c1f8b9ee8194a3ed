# expect: tag:yaml.org,2002:binary
# expect: is not allowed
# line: 6
blockrun: 1
name: binary_tag
description: !!binary aGVsbG8=
blocks:
  c: {type: Constant, value: 1.0}
