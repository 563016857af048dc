# expect: 7:1: malformed YAML: found character '\t' that cannot start any token
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
	modes: {}
