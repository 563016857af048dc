# expect: 9:5: place 'sink' is unbounded: its tokens can grow without limit (give it a capacity or consum
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
petri:
  places:
    a: {active: reach}
    sink: null
  marking: [a]
  transitions:
    grow: {in: a, out: [a, sink], when: "t > 1"}
    stop: {in: a, out: sink}
  final: [sink]
