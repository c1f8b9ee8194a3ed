# expect: parameter 'n' of Mux
# line: 7
blockrun: 1
name: mux_fractional_n
blocks:
  c: {type: Constant, value: 1.0}
  m: {type: Mux, n: 2.5, inputs: [c, c]}
