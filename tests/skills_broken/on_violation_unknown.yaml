# expect: 8:64: mode 'reach': on_violation mode 'saef' does not exist (did you mean 'safe'?)
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], invariant: "t < 5", on_violation: saef, exits: [{to: safe}]}
    safe: {final: true}
