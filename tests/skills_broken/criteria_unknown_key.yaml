# expect: 5:84: unknown criterion 'phse' (did you mean 'phase'?); allowed: all, any, not, expr, phase, err
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4]}, done_when: {all: [{phse: 0.99}]}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
