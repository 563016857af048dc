# expect: 9:5: mode 'stuck' has no exits and is not final: the skill would stop there
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: stuck}]}
    stuck: {active: [reach]}
    done: {final: true}
