# expect: parameter 'value' of Constant: unknown name 'yes'
# (YAML 1.2: only true/false are booleans, so 'yes' is a string, read as an expression)
# line: 7
blockrun: 1
name: yaml_yes_is_a_string
blocks:
  c: {type: Constant, value: yes}
