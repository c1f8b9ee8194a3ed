# expect: invalid YAML
# line: 7
blockrun: 1
name: tab_indent
blocks:
  c: {type: Constant, value: 1.0}
	g: {type: Gain, inputs: [c]}
