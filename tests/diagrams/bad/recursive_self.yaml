# expect: subsystem files include each other
# expect: recursive_self.yaml -> recursive_self.yaml
# line: 7
blockrun: 1
name: recursive_self
blocks:
  me: {type: Subsystem, diagram: recursive_self.yaml}
