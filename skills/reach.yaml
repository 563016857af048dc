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
    done_when: {reached: true}  # arrived: within 1 mm of its goal and slower than 1 cm/s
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
          when: {done: reach}
          reset: {hold: {g: "goal('reach')"}}   # hold the reach's goal, not wherever the hand is
    hold:
      active: [hold]
      final: true               # the skill ends when the hold is done (its timeout)
