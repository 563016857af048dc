# expect: 5:6: learnable 's': init 1.5 outside [0.5, 1.0]
skill: b
robot: panda
learnable:
  s: {init: 1.5, low: 0.5, high: 1.0}
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
