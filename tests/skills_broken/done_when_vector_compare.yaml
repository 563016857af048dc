# expect: 6:66: a comparison needs a number, got a vector in expression "pos('panda_hand') < goal"
skill: b
robot: panda
constants: {goal: [0.5, 0, 0.4]}
primitives:
  reach: {frame: panda_hand, discrete: {goal: goal}, done_when: "pos('panda_hand') < goal"}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
