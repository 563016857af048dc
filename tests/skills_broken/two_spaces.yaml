# expect: 5:10: primitive 'reach': give exactly one space: 'joints: [0, 1, ...]' or 'frame: <name>' (got b
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, joints: [0, 1, 2], discrete: {goal: [0.5, 0.0, 0.4]}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
