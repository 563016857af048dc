# expect: 5:40: primitive 'reach': 'priority' must be an integer in [0, 1000] (limit tasks.value_limits.PRIORITY_MAX = 1000), got a string 'high'
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, priority: high, discrete: {goal: [0.5, 0.0, 0.4]}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
