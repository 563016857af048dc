# expect: 8:71: a string ('slow') can only name a primitive, frame or event inside phase(), pos(), event()
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, reset: {reach: {tau: "'slow'"}}}]}
    done: {final: true}
