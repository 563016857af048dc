# A sequential reach: move the hand to a point above the table, then hold it there.
skill: reach
robot: panda
description: Reach a point in front of the robot with the hand, then hold the position.

constants:
  goal: [0.5, 0.0, 0.4]        # [m] in the base frame

primitives:
  reach:
    frame: panda_hand
    discrete: {goal: goal, duration: 2.0, n_basis: 10}   # zero forcing: a smooth point-to-point move
    gains: {kp: 150}
    done_when: {all: [{phase: 0.99}, {error: 0.01}]}
  hold:
    base: reach                 # same frame and gains ...
    discrete: {duration: 0.5}   # ... a short settle; its goal is set when it starts
    done_when: {timeout: 1.0}

automaton:
  start: reach
  modes:
    reach:
      active: [reach]
      exits:
        - to: hold
          when: "phase('reach') > 0.95 and dist('panda_hand', goal) < 0.01"
          reset: {hold: {g: "pos('panda_hand')"}}
    hold:
      active: [hold]
      final: true
