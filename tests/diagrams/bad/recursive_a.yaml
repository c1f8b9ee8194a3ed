# expect: subsystem files include each other
# expect: recursive_a.yaml -> recursive_b.yaml -> recursive_a.yaml
# file: sub/recursive_b.yaml
# line: 5
blockrun: 1
name: recursive_a
blocks:
  b: {type: Subsystem, diagram: sub/recursive_b.yaml}
