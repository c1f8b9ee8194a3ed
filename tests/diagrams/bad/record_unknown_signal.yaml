# expect: unknown block 'gg'
# line: 10
# hint: did you mean 'g'
blockrun: 1
name: record_unknown_signal
blocks:
  c: {type: Constant, value: 1.0}
  g: {type: Gain, gain: 2.0, inputs: [c]}
record:
  y: gg
