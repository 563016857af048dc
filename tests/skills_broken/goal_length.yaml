# expect: 5:47: primitive 'reach' goal: expected 3 values (the primitive's space has 3 dimensions), got 2
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0]}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
