# expect: 8:42: invariant "pos('panda_hand') - [0, 0, 0.1]" is a vector, expected a condition (compare it,
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], invariant: "pos('panda_hand') - [0, 0, 0.1]", exits: [{to: done}]}
    done: {final: true}
