# expect: unknown key 'tend' in 'simulation'
# line: 6
# hint: did you mean 't_end'
blockrun: 1
name: unknown_simulation_key
simulation: {tend: 1.0}
blocks:
  c: {type: Constant, value: 1.0}
