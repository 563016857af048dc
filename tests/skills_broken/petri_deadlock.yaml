# expect: 7:32: deadlock: marking b (after split) enables no transition and is not final
skill: b
robot: panda
primitives:
  reach: {frame: panda_hand, discrete: {goal: [0.5, 0.0, 0.4], duration: 1.0}}
petri:
  places: {a: {active: reach}, b: null, c: null}
  marking: [a]
  transitions:
    split: {in: a, out: b}
    need_two: {in: [b, c], out: a}
  final: [[a, c]]
