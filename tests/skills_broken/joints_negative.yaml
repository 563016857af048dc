# expect: 5:23: primitive 'reach': 'joints' must be a non-empty list of joint indices (integers >= 0), got
skill: b
robot: panda
primitives:
  reach: {joints: [0, -1], discrete: {goal: [0, 0]}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
