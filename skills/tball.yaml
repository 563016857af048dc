skill: tball
robot: panda
description: >
  T-ball (proposal Fig. 3.9): the Panda holds a bat and swings through a ball on a tee. The
  swing is a joint-space DMP imitated from a teacher's demonstration (lab/applications/tball.py:
  minimum jerk from the wind-up through the ball, swung for a lower tee), which grazes the
  top of the ball; `motorik learn skills/tball.yaml` refines its weights and its duration so
  that the ball flies far along +y.

constants:
  windup: [-1.2, 0.4, 0.0, -1.4, 0.0, 3.37, 0.785]   # [rad] the bat horizontal, wound back
  follow: [1.2, 0.4, 0.0, -1.4, 0.0, 3.37]            # joints 0-5 at the follow-through

learnable:
  swing_time: {init: 2.2, low: 1.2, high: 3.0}        # [s] the swing's duration (tau)

scene:
  objects:
    ground: {shape: plane, friction: 0.8, restitution: 0.5, color: [0.35, 0.55, 0.3]}
    tee:                               # its top face at 0.63 m, 1.0 m from the base axis
      shape: cylinder
      radius: 0.02
      length: 0.63
      position: [1.0, 0.0, 0.315]
      fixed: true
      friction: 0.8
      color: [0.9, 0.5, 0.1]
    ball:                              # a baseball's mass, resting on the tee
      shape: sphere
      radius: 0.035
      mass: 0.145
      position: [1.0, 0.0, 0.6651]
      friction: 0.6
      restitution: 0.55                # DART multiplies the two: 0.55 on the bat, a baseball's on wood
      color: [0.95, 0.95, 0.95]
    bat:                               # welded to the hand along its z axis; at q1 = 0 of the
      shape: cylinder                  # swing posture its sweet spot passes through the ball
      radius: 0.025
      length: 0.5
      mass: 0.3
      attach: panda_hand
      position: [0.0, 0.0, 0.30]
      friction: 0.6
      restitution: 1.0
      color: [0.55, 0.35, 0.2]

primitives:
  windup:
    joints: [0, 1, 2, 3, 4, 5, 6]
    discrete: {goal: windup, duration: 2.0}
    done_when: "(norm(q - windup) < 0.005 and speed() < 0.02) or time_active('windup') > 6"
  swing:                               # the imitation of the teacher (joints 0-5; 5 basis functions each)
    joints: [0, 1, 2, 3, 4, 5]
    discrete:
      goal: follow
      duration: 2.2
      n_basis: 5
      weights:
        - [0.045598, -2.978655, -3.508563, 5.907863, -0.008718]
        - [0.028593, -0.06978, -0.500219, 0.783911, -2.112119]
        - [0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0]
    gains: {kp: 400, kd: 40}
    done_when: {reached: true}         # the skill ends at rest in the follow-through
  wrist:                               # the flange roll only turns the bat about its axis: held
    joints: [6]
    discrete: {goal: [0.785], duration: 0.5}
    gains: {kp: 400, kd: 40}
    done_when: {reached: true}

automaton:
  start: windup
  modes:
    windup:
      active: [windup]
      exits:
        - to: swing
          when: "done('windup')"
          reset: {swing: {tau: swing_time}}
    swing:
      active: [swing, wrist]
      final: true

learning:
  reward:
    kind: ball_distance
    object: ball
    direction: [0.0, 1.0]              # the swing drives the ball towards +y
    effort: 1.0e-5                     # x integral |u|^2 dt [1/(N^2 m^2 s)]
    contacts: [[bat, ground], [bat, tee]]
    contact_penalty: 2.0               # per second the bat touches the ground or the tee
    limit_penalty: 0.2                 # per second a joint limit binds
  weights: [swing]
  weight_span: 0.6                     # [rad] each weight explores within +-0.6 of the imitation's
  start: windup                        # episodes start at rest in the wind-up posture
  max_duration: 3.5
