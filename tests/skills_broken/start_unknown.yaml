# expect: 7:10: automaton: start mode 'rech' does not exist (did you mean 'reach'?)
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  start: rech
  modes:
    reach: {active: [reach], exits: [{to: done}]}
    done: {final: true}
