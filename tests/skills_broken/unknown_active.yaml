# expect: 8:29: mode 'reach': unknown primitive 'posture'
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
automaton:
  modes:
    reach: {active: [reach, posture], exits: [{to: done}]}
    done: {final: true}
