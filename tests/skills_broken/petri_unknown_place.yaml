# expect: 10:22: transition 'go': unknown place 'ned' (did you mean 'end'?)
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
petri:
  places: {a: {active: reach}, end: null}
  marking: [a]
  transitions:
    go: {in: a, out: ned}
  final: [end]
