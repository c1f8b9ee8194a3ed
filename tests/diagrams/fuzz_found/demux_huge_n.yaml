# expect: parameter 'n' of Demux
# line: 9
# Found by tests/engine/test_fuzz.py: Demux.output_ports() builds 10**12 ports (compiler.py,
# _infer) before the shapes are checked: a hang that eats memory instead of an error.
blockrun: 1
name: demux_huge_n
blocks:
  c: {type: Constant, value: [1.0, 2.0]}
  d: {type: Demux, n: 1000000000000, inputs: [c]}
