# expect: 2:1: a skill needs exactly one graph: 'automaton:' (modes and edges) or 'petri:' (places and tr
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach], exits: [{to: done, when: "done('reach')"}]}
    done: {final: true}
petri: {places: {p: null}, transitions: {}, marking: [p], final: [p]}
