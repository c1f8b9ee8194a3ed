# included by ../recursive_a.yaml, which it includes back
blockrun: 1
name: recursive_b
blocks:
  a: {type: Subsystem, diagram: ../recursive_a.yaml}
