# expect: merge keys
# line: 8
blockrun: 1
name: merge_key
blocks:
  c: &base {type: Constant, value: 1.0}
  d:
    <<: *base
    value: 2.0
