# expect: params refer to each other in a cycle
# expect: a -> b -> a
# line: 7
blockrun: 1
name: param_cycle
params:
  a: b
  b: a
blocks:
  c: {type: Constant, value: a}
