# expect: parameter 'n' of Mux
# line: 10
# Found by tests/engine/test_fuzz.py: a port count without an upper bound. Mux.input_ports()
# builds 10**12 Port objects (elaborate.py, _Elaborator.level): a hang that eats memory instead
# of an error. Logic and MinMax take the same unbounded 'n'.
blockrun: 1
name: mux_huge_n
blocks:
  c: {type: Constant, value: 1.0}
  m: {type: Mux, n: 1000000000000, inputs: [c, c]}
