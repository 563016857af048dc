# expect: 7:33: malformed YAML: expected ',' or ']', but got '}'
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes: {reach: {active: [reach}
