# expect: 8:65: mode 'reach' exit 1: 'reach' has no resettable parameter 'goal' (did you mean 'g'?); allow
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, reset: {reach: {goal: [0, 0, 0]}}}]}
    done: {final: true}
