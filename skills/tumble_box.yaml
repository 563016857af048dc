skill: tumble_box
robot: panda
description: >
  Box tumbling (proposal Fig. 2.1 b, without a ballistic phase): a finger on the hand comes
  behind a tall box standing on a table, pushes it near its top with a force superimposed on
  the pushing stroke until it tips over its far edge onto its next face, and withdraws.
  Sequenced primitives (approach, push, withdraw) superimposed on a posture primitive in the
  null space; the push presses with a learnable force, measured by the wrist sensor.
  `motorik learn` refines the push (force, height, length, duration) over randomised box poses.

constants:
  rest: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]

learnable:
  push_force: {init: 2.5, low: 0.0, high: 15.0}      # [N] pressed on the box during the stroke
  push_height: {init: 0.04, low: -0.04, high: 0.075} # [m] of the contact above the box's centre
  push_length: {init: 0.06, low: 0.02, high: 0.20}   # [m] of the stroke
  push_time: {init: 1.5, low: 0.5, high: 3.0}        # [s] its duration

scene:
  objects:
    table:
      shape: box
      size: [0.7, 0.9, 0.05]
      position: [0.5, 0.0, 0.425]    # top face at 0.45 m
      fixed: true
      friction: 0.9
      color: [0.6, 0.45, 0.3]
    box:                             # 8 x 8 x 16 cm, standing upright
      shape: box
      size: [0.08, 0.08, 0.16]
      mass: 0.4
      position: [0.55, 0.0, 0.5301]
      friction: 0.9
      color: [0.3, 0.5, 0.85]
    finger:                          # a rod pointing forward (+x) below the hand: its tip touches the box
      shape: capsule
      radius: 0.012
      length: 0.06
      mass: 0.05
      attach: panda_hand
      position: [0.05, 0.0, 0.06]    # in the hand's frame; the tip's surface is 9.2 cm ahead of the hand
      rpy: [0.0, 1.5708, 0.0]
      friction: 0.5
      color: [0.2, 0.2, 0.2]
  sensors:
    hand: {link: panda_hand, noise_force: 0.1, seed: 2}

primitives:
  approach:                          # to a point behind the box at the push height (the tip 1.5 cm off its face)
    frame: panda_hand
    discrete: {duration: 1.5}
    gains: {kp: 200, kd: 28}
  push:
    frame: panda_hand
    discrete: {duration: 1.5}
    gains: {kp: 200, kd: 28}
    force: {law: push, sensor: hand, normal: [-1, 0, 0], target: push_force, gain: 2}
  withdraw:
    frame: panda_hand
    discrete: {duration: 0.6}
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
      reset: {approach: {g: "pos('box') + [-0.147, 0, 0.06 + push_height]"}}
      exits:
        - to: push
          when: "done('approach')"
          reset: {push: {g: "pos('panda_hand') + [push_length, 0, 0]", tau: push_time}}
    push:
      active: [push, posture]
      exits:
        - to: withdraw
          when: "done('push')"
          reset: {withdraw: {g: "pos('panda_hand') + [-0.08, 0, 0.10]"}}
    withdraw:
      active: [withdraw, posture]
      final: true

learning:
  reward:
    kind: tumble
    object: box
    angle: 1.5708                    # tipped onto the next face: its up axis turned by 90 deg
    success_bonus: 1.0
    time: 0.05
    effort: 1.0e-6
    contacts: [[finger, table]]
    contact_penalty: 2.0
  start: rest
  max_duration: 8.0
