# expect: 6:13: primitive 'b': 'base' cycle a -> b -> a
skill: b
robot: panda
primitives:
  a: {base: b, frame: panda_hand, discrete: {goal: [0.5, 0, 0.4]}}
  b: {base: a}
  reach: {base: a}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
