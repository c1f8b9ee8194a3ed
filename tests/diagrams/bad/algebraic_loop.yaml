# expect: algebraic loop
# expect: s.out -> g.in
# expect: g.out -> s.in2
# line: 9|10
blockrun: 1
name: algebraic_loop
blocks:
  c: {type: Constant, value: 1.0}
  s: {type: Sum, signs: "+-", inputs: [c, g]}
  g: {type: Gain, gain: 2.0, inputs: [s]}
