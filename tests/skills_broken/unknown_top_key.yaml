# expect: 4:1: skill file: unknown key 'primitivs' (did you mean 'primitives'?); allowed: skill, robot, d
skill: b
robot: panda
primitivs:
  x: {}
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
