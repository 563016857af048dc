# expect: 5:10: primitive 'reach': give exactly one source: 'discrete: {...}', 'rhythmic: {...}', 'file: x
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, gains: {kp: 10}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
