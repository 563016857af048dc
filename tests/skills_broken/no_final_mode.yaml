# expect: 8:5: automaton: no mode is 'final: true', so the skill never completes
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: reach, when: "t > 1"}]}
