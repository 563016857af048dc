# expect: 5:41: primitive 'reach' discrete: unknown key 'goall' (did you mean 'goal'?); allowed: goal, dur
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goall: [0.5, 0.0, 0.4]}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
