"""What the motors can carry: the static torque a payload (tools welded to links) needs.

A tool welded to a link enters the controller's model (`RobotModel.with_tools`); whether the
arm can then hold it is a question of its torque limits: at a posture ``q`` the joints must
produce the gravity torque ``G(q)`` of the arm and its tools (4.1 at rest, ``M q̈ = u + F``
with ``q̇ = q̈ = 0``: ``u = G(q)``). Two checks:

* `check_payload` refuses (RobotError naming the tool and the joint) tools whose gravity
  torque at the posture the run starts in exceeds ``CARRY_FRACTION`` of a torque limit: the
  controller could not hold them still, let alone move them, and the safe hold could not
  keep the arm inside its box;
* `payload_reach` samples the joint box (seeded) and says in which fraction of it the
  torque limits cannot hold the arm and its tools (`motorik check` warns about it).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import RobotError

__all__ = ["CARRY_FRACTION", "check_payload", "gravity_torque", "payload_reach"]

CARRY_FRACTION = 0.9  # of the torque limit: the rest is left to the safe hold's damping and the tasks


def gravity_torque(model, q) -> np.ndarray:
    """``G(q)`` (nv,) [N m] of a `RobotModel` (arm and tools), on its own data."""
    return np.array(pin.computeGeneralizedGravity(model.pin_model, model.pin_model.createData(), np.asarray(q, float)))


def _excess(model, q, tau_max) -> tuple[int, float]:
    """The joint whose gravity torque most exceeds ``CARRY_FRACTION`` of its limit (index, |G|), or (-1, 0)."""
    g = np.abs(gravity_torque(model, q))
    ratio = np.where(np.isfinite(tau_max), g / (CARRY_FRACTION * tau_max), 0.0)
    i = int(np.argmax(ratio))
    return (i, float(g[i])) if ratio[i] > 1.0 else (-1, 0.0)


def check_payload(model, tools, q=None) -> None:
    """Raise RobotError if the arm cannot hold ``tools`` (SceneObjects with ``attach``) at ``q``
    (default its rest posture): the first tool, in declaration order, after which a joint's
    gravity torque exceeds ``CARRY_FRACTION`` of its torque limit is named, with the joint,
    the torque it needs [N m] and its limit. Non-finite torques (an absurd mass) count as beyond."""
    q = model.q_rest if q is None else np.asarray(q, dtype=float)
    tau_max = np.asarray(model.tau_max, dtype=float)
    tau_max = np.where(tau_max > 0, tau_max, np.inf)  # a URDF effort of 0 means "no limit"
    carried = []
    for tool in tools:
        carried.append(tool)
        with_tool = model.with_tools(carried)
        i, g = _excess(with_tool, q, tau_max)
        if i < 0 and np.isfinite(gravity_torque(with_tool, q)).all():
            continue
        if i < 0:
            i, g = 0, float("inf")
        raise RobotError(
            f"scene object '{tool.name}': the arm cannot carry it ({tool.mass:g} kg on {tool.attach}): holding it at "
            f"the rest posture needs {g:.4g} N m at {model.joint_names[i]}, beyond {CARRY_FRACTION:.0%} of its "
            f"torque limit {tau_max[i]:.4g} N m (a lighter tool, or one closer to the link)")


def payload_reach(model, samples: int = 256, seed: int = 0) -> tuple[float, str]:
    """The fraction of the joint box (``samples`` postures drawn uniformly, seeded) in which some
    joint's gravity torque exceeds its torque limit, and one line about the worst posture
    ("" when the limits hold everywhere). Unbounded joints are sampled over ``[-π, π]``."""
    lo = np.where(np.isfinite(model.q_lower), model.q_lower, -np.pi)
    hi = np.where(np.isfinite(model.q_upper), model.q_upper, np.pi)
    tau_max = np.where(np.asarray(model.tau_max) > 0, model.tau_max, np.inf)
    rng = np.random.default_rng(seed)
    data = model.pin_model.createData()
    worst, where, bad = 1.0, "", 0
    for _ in range(samples):
        q = rng.uniform(lo, hi)
        g = np.abs(pin.computeGeneralizedGravity(model.pin_model, data, q))
        ratio = g / tau_max
        i = int(np.argmax(ratio))
        if ratio[i] > 1.0 or not np.isfinite(ratio[i]):
            bad += 1
            if not ratio[i] <= worst:
                worst = ratio[i]
                where = f"{model.joint_names[i]} needs {g[i]:.4g} N m of its {tau_max[i]:.4g}"
    return bad / samples, where
