# expect: 8:56: unknown function 'phaze' (did you mean 'phase'?) in expression "phaze('reach') > 0.9"
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "phaze('reach') > 0.9"}]}
    done: {final: true}
