# expect: 11:35: unknown primitive 'reech' (did you mean 'reach'?) in expression "phase('reech') > 0.9"
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach:
      active: [reach]
      exits:
        - {to: done, when: "phase('reech') > 0.9"}
    done: {final: true}
