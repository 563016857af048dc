# The motorized travelling salesman (proposal Fig. 2.3): the hand connects four points in
# a vertical plane in front of the robot, one discrete primitive per stroke. Each switch
# to the next stroke happens at a learnable phase of the current one: below 1 the strokes
# blend (co-articulation), and a learner can tune the four switch phases.
skill: travelling_salesman
robot: panda
description: Visit four points in the plane x = 0.5 m with smooth, learnable transitions.

constants:
  a: [0.50, -0.15, 0.55]      # [m] base frame
  b: [0.50,  0.15, 0.55]
  c: [0.55,  0.15, 0.35]
  d: [0.55, -0.15, 0.35]
  rest: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]

learnable:                     # phase of the current stroke at which the next one starts
  switch_ab: {init: 0.9, low: 0.5, high: 1.0}
  switch_bc: {init: 0.9, low: 0.5, high: 1.0}
  switch_cd: {init: 0.9, low: 0.5, high: 1.0}

primitives:
  stroke:                      # template: every stroke is a hand reach ...
    abstract: true
    frame: panda_hand
    discrete: {duration: 1.2, n_basis: 10}
    gains: {kp: 200, kd: 28}
    done_when: {reached: true}  # arrived (only the last stroke waits for it: the others blend)
  to_a: {base: stroke, discrete: {goal: a, duration: 2.0}}   # ... differing in the goal
  to_b: {base: stroke, discrete: {goal: b}}
  to_c: {base: stroke, discrete: {goal: c}}
  to_d: {base: stroke, discrete: {goal: d}}
  posture:                     # null-space posture, active throughout (never restarted)
    joints: [0, 1, 2, 3, 4, 5, 6]
    discrete: {goal: rest, duration: 2.0}
    gains: {kp: 10}
    priority: 1
  hold:
    frame: panda_hand
    discrete: {duration: 0.3}
    gains: {kp: 200, kd: 28}
    done_when: {timeout: 0.5}

automaton:
  start: to_a
  modes:
    stroke:                    # template: stay above the table, else stop and hold
      abstract: true
      invariant: "pos('panda_hand')[2] > 0.15"
      on_violation: hold
    to_a:
      base: stroke
      active: [to_a, posture]
      exits: [{to: to_b, when: {phase: {to_a: switch_ab}}}]
    to_b:
      base: stroke
      active: [to_b, posture]
      exits: [{to: to_c, when: {phase: {to_b: switch_bc}}}]
    to_c:
      base: stroke
      active: [to_c, posture]
      exits: [{to: to_d, when: {phase: {to_c: switch_cd}}}]
    to_d:
      base: stroke
      active: [to_d, posture]
      exits:
        - to: hold
          when: {done: to_d}
          reset: {hold: {g: "goal('to_d')"}}   # settle exactly on the last point
    hold:
      active: [hold, posture]
      final: true
