# expect: in is a vector of 3; expected a vector of 2
# line: 7
blockrun: 1
name: demux_sizes_mismatch
blocks:
  v: {type: Constant, value: [1.0, 2.0, 3.0]}
  d: {type: Demux, sizes: [1, 1], inputs: [v]}
