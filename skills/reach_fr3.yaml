# The reach of skills/reach.yaml on the Franka Research 3: move the hand to a point in front of
# the robot, then hold it there. Free space only, so it runs on a real FR3 as it does in DART:
#   motorik run reach_fr3                          # DART, in this process
#   motorik run reach_fr3 --robot-ip 172.16.0.2    # the robot (or franky-sim at 127.0.0.1)
skill: reach_fr3
robot: fr3
description: Reach a point in front of the FR3 with the hand's tool centre point, then hold the position.

constants:
  goal: [0.45, 0.15, 0.35]     # [m] in the base frame; the ready pose holds the TCP at (0.31, 0, 0.49)

primitives:
  reach:
    frame: hand_tcp
    discrete: {goal: goal, duration: 2.0, n_basis: 10}   # zero forcing: a smooth point-to-point move
    # stiff: Coulomb friction in the joints (franky-sim's MuJoCo FR3 has ~1 N m, as a real arm) stalls a
    # soft attractor short of its goal: through franky-sim kp 600 stopped 2.9 mm short, kp 2500 0.8 mm
    gains: {kp: 2500}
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
