# expect: 8:12: unsupported YAML tag 'tag:yaml.org,2002:python/object:os.system' on a mapping
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: !!python/object:os.system {active: [reach]}
