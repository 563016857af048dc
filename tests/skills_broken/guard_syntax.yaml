# expect: 8:56: bad expression "phase('reach') >> ": invalid syntax
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "phase('reach') >> "}]}
    done: {final: true}
