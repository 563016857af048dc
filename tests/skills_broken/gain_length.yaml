# expect: 5:42: primitive 'reach': gains 'kp' has 2 values for 3 dimensions
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, gains: {kp: [1, 2]}, discrete: {goal: [0.5, 0, 0.4]}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
