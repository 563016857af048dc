# expect: 8:56: attribute access not allowed in expression 't.__class__ > 0'
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "t.__class__ > 0"}]}
    done: {final: true}
