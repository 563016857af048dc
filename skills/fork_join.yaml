# Fork/join: the hand reaches a point (priority 0, task space) while the arm moves to a
# comfortable posture (priority 1, joint space, acting only in the reach's null space).
# Both start in the same tick (fork) and the skill goes on only when both are done (join).
skill: fork_join
robot: panda
description: Reach with the hand while settling the arm's posture in the null space; join, then hold.

constants:
  target: [0.55, 0.10, 0.45]                       # [m] base frame
  rest: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]  # [rad] a comfortable Panda posture

primitives:
  reach:
    frame: panda_hand
    discrete: {goal: target, duration: 2.5}
    gains: {kp: 150}
    priority: 0
    done_when: {reached: true}       # arrived: within 1 mm of the target and slower than 1 cm/s
  posture:
    joints: [0, 1, 2, 3, 4, 5, 6]
    discrete: {goal: rest, duration: 2.5}
    gains: {kp: 25}
    priority: 1
    done_when: {phase: 0.99}         # in the reach's null space it cannot arrive exactly: its phase
  hold:
    frame: panda_hand
    discrete: {duration: 0.5}        # its goal is the reach's goal, set at the join
    gains: {kp: 150}
    done_when: {timeout: 1.0}

petri:
  places:
    ready:                            # no primitive: the token waits here for the fork
    reaching: {active: reach}
    posing: {active: posture}
    holding: {active: [hold, posture]}   # posture stays active across the join: not restarted
  marking: [ready]
  transitions:
    fork: {in: ready, out: [reaching, posing]}
    join:
      in: [reaching, posing]
      out: holding
      when: {all: [{done: reach}, {done: posture}]}
      reset: {hold: {g: "goal('reach')"}}
  final: [holding]                    # a final hold: the skill ends when hold (and posture) are done
