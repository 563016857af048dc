# expect: 8:43: mode 'reach' exit 1: unknown target mode 'dne' (did you mean 'done'?)
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: dne, when: true}]}
    done: {final: true}
