# expect: vector of 3
# expect: vector of 2
# line: 8
blockrun: 1
name: integrator_initial_shape
blocks:
  v: {type: Constant, value: [1.0, 2.0, 3.0]}
  i: {type: Integrator, initial: [0.0, 0.0], inputs: [v]}
