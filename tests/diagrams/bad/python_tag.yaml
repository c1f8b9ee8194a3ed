# expect: tag:yaml.org,2002:python/object/apply:os.system
# expect: is not allowed
# line: 7
blockrun: 1
name: python_tag
blocks:
  c: {type: Constant, value: !!python/object/apply:os.system ["echo PWNED-BY-YAML"]}
