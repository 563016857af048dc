skill: wipe_table
robot: panda
description: >
  Wipe a table: the hand comes down onto the table, then presses a sponge with 10 N while a
  rhythmic primitive wipes circles in the table's plane (hybrid position/force control,
  proposal 4.37-4.40, closed on the wrist force/torque sensor); then it lifts off.

constants:
  above: [0.45, 0.0, 0.58]          # [m] the hand 13 cm above the table (the sponge 1 cm above it)
  rest: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]

scene:
  objects:
    table:
      shape: box
      size: [0.7, 0.9, 0.05]
      position: [0.5, 0.0, 0.425]    # top face at 0.45 m
      fixed: true
      friction: 0.3
      color: [0.6, 0.45, 0.3]
    sponge:
      shape: box
      size: [0.09, 0.06, 0.03]
      mass: 0.05
      attach: panda_hand             # held by the fingers: its face is 12 cm beyond the hand frame,
      position: [0.0, 0.0, 0.105]    # 7 mm beyond the fingertips (the robot's links collide too)
      friction: 0.3
      color: [0.95, 0.85, 0.2]
  sensors:
    hand: {link: panda_hand, noise_force: 0.2, noise_torque: 0.005, seed: 1}

primitives:
  approach:
    frame: panda_hand
    discrete: {goal: above, duration: 1.5}
    gains: {kp: 200, kd: 28}
  touch:                             # slowly down until the sponge touches (goal 3 cm below the top)
    frame: panda_hand
    discrete: {duration: 1.5}
    gains: {kp: 200, kd: 28}
  wipe:                              # circles of 6 cm radius, 2 s each, pressing 10 N
    frame: panda_hand
    rhythmic:
      period: 2.0
      n_basis: 8
      weights:
        - [0.06, 0.0424, 0.0, -0.0424, -0.06, -0.0424, 0.0, 0.0424]
        - [0.0, 0.0424, 0.06, 0.0424, 0.0, -0.0424, -0.06, -0.0424]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    gains: {kp: 400, kd: 40}
    force: {law: hybrid, sensor: hand, normal: [0, 0, 1], target: 10, gain: 5}
  lift:
    frame: panda_hand
    discrete: {duration: 1.0}
    gains: {kp: 200, kd: 28}
    done_when: {reached: true}        # the skill ends when the hand has arrived
  posture:
    joints: [0, 1, 2, 3, 4, 5, 6]
    discrete: {goal: rest, duration: 1.0}
    gains: {kp: 25}
    priority: 1

automaton:
  start: approach
  modes:
    approach:
      active: [approach, posture]
      exits:
        - to: touch
          when: "done('approach')"
          reset: {touch: {g: "pos('panda_hand') - [0, 0, 0.05]"}}
    touch:
      active: [touch, posture]
      exits:
        - to: wipe
          when: "contact('hand', 'table') and force('hand')[2] > 1"
          reset: {wipe: {g: "pos('panda_hand') - [0.06, 0, 0]"}}
        - to: lift                   # nothing there: give up
          when: "done('touch')"
          reset: {lift: {g: "pos('panda_hand') + [0, 0, 0.1]"}}
    wipe:
      active: [wipe, posture]
      exits:
        - to: lift
          when: "time_in_mode >= 6.0"
          reset: {lift: {g: "pos('panda_hand') + [0, 0, 0.1]"}}
    lift:
      active: [lift, posture]
      final: true
