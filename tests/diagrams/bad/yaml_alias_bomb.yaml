# expect: alias
# line: any
# run: subprocess
# Nine levels of ten-fold YAML aliases: a few hundred bytes that stand for 10**9 numbers.
# Loading must refuse it quickly instead of expanding it (memory and time).
blockrun: 1
name: yaml_alias_bomb
params:
  l0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
  l1: &a1 [*a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0, *a0]
  l2: &a2 [*a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1, *a1]
  l3: &a3 [*a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2, *a2]
  l4: &a4 [*a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3, *a3]
  l5: &a5 [*a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4, *a4]
  l6: &a6 [*a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5, *a5]
  l7: &a7 [*a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6, *a6]
  l8: &a8 [*a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7, *a7]
blocks:
  c: {type: Constant, value: 1.0}
