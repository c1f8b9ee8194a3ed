# expect: subsystem 's' has no param 'kk'
# line: 12
# hint: did you mean 'k'
blockrun: 1
name: subsystem_unknown_param
blocks:
  c: {type: Constant, value: 1.0}
  s:
    type: Subsystem
    diagram: sub/gain_sub.yaml
    params:
      kk: 3.0
    inputs: [c]
