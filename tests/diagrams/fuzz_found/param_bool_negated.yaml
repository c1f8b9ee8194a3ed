# expect: boolean
# line: 8|10
# Found by tests/engine/test_fuzz.py: a boolean param passes the loader (bool is an int) and
# '-c' reached numpy's boolean negative: a TypeError from expr.py instead of a located error.
blockrun: 1
name: param_bool_negated
params:
  c: false
blocks:
  k: {type: Constant, value: -c}
