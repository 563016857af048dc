# expect: 8:55: a criterion mapping has exactly one key (all, any, not, expr, phase, error, speed, timeout
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: {phase: {reach: 0.9}, error: {reach: 0.1}}}]}
    done: {final: true}
