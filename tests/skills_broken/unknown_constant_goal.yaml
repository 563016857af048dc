# expect: 6:47: primitive 'reach' goal: unknown constant 'targt' (did you mean 'target'?)
skill: b
robot: panda
constants: {target: [0.5, 0, 0.4]}
primitives:
  reach: {frame: panda_hand, discrete: {goal: targt}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
