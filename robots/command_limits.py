"""A robot vendor's limits on the command stream, the shaping that keeps a command inside them,
and the check of a logged stream against them.

A real arm stops with a reflex when the torque it is sent changes too fast or its joints leave
what its interface accepts (for the Franka: the FCI's documented limits, ``FR3_LIMITS``); a
simulator does not complain. So motorik shapes every command before it leaves
(`TorqueShaper`: magnitude, then rate) and checks what it sent (`check_stream`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CommandLimits", "FR3_LIMITS", "StreamCheck", "TorqueShaper", "check_stream"]


@dataclass(frozen=True)
class CommandLimits:
    """Per-joint limits (each (nv,)) a robot's interface enforces on its command stream.

    q_lower, q_upper [rad]; dq_max [rad/s]; ddq_max [rad/s²]; dddq_max [rad/s³]; tau_max [N m]
    (on the torque sent, i.e. without the gravity the robot adds itself); dtau_max [N m/s]."""

    q_lower: tuple[float, ...]
    q_upper: tuple[float, ...]
    dq_max: tuple[float, ...]
    ddq_max: tuple[float, ...]
    dddq_max: tuple[float, ...]
    tau_max: tuple[float, ...]
    dtau_max: tuple[float, ...]
    source: str = ""


# Franka Research 3, "Limits for Franka Research 3" of the FCI documentation
# (https://frankarobotics.github.io/docs/control_parameters.html)
FR3_LIMITS = CommandLimits(
    q_lower=(-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159),
    q_upper=(2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159),
    dq_max=(2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26),
    ddq_max=(10.0,) * 7,
    dddq_max=(5000.0,) * 7,
    tau_max=(87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
    dtau_max=(1000.0,) * 7,
    source="FCI documentation, limits for Franka Research 3",
)


class TorqueShaper:
    """Keeps a torque command (nv,) [N m] inside ``|tau| <= tau_max`` and
    ``|tau_k − tau_{k−1}| <= dtau_max · dt`` (libfranka's rate limiter, done by motorik so that
    what is sent is known and recorded).

    ``shape(tau)`` returns the command to send (a buffer the next call overwrites) and sets
    ``mask``, the joints it changed; ``shaped`` counts the calls that changed anything.
    ``reset(tau)`` takes ``tau`` as the last command sent (what the robot holds at activation)."""

    def __init__(self, limits: CommandLimits, dt: float, margin: float = 0.98):
        # a margin under the documented limit: the robot differentiates what it receives, and a
        # command exactly at the limit would be one rounding away from a reflex
        self.tau_max = np.asarray(limits.tau_max, dtype=float) * margin
        self.step_max = np.asarray(limits.dtau_max, dtype=float) * float(dt) * margin
        n = self.tau_max.shape[0]
        self.last = np.zeros(n)
        self.out = np.zeros(n)
        self.mask = np.zeros(n, dtype=bool)
        self._lo = np.zeros(n)
        self._hi = np.zeros(n)
        self.shaped = 0

    def reset(self, tau=None) -> None:
        self.last[:] = 0.0 if tau is None else np.asarray(tau, dtype=float)

    def shape(self, tau: np.ndarray) -> np.ndarray:
        lo, hi, out = self._lo, self._hi, self.out
        np.subtract(self.last, self.step_max, out=lo)
        np.maximum(lo, -self.tau_max, out=lo)
        np.add(self.last, self.step_max, out=hi)
        np.minimum(hi, self.tau_max, out=hi)
        np.maximum(tau, lo, out=out)
        np.minimum(out, hi, out=out)
        np.not_equal(out, tau, out=self.mask)
        if self.mask.any():
            self.shaped += 1
        self.last[:] = out
        return out


@dataclass
class StreamCheck:
    """Worst use of each limit over a logged stream, as a fraction of the limit (1.0 = at it)."""

    samples: int
    position: float  # worst approach: 1.0 = on a position limit, > 1 beyond it
    velocity: float
    acceleration: float
    jerk: float
    torque: float
    torque_rate: float
    violations: list

    @property
    def ok(self) -> bool:
        return not self.violations

    def line(self) -> str:
        return (f"{self.samples} commands: torque {self.torque:.0%} of its limit, torque rate {self.torque_rate:.0%}, "
                f"velocity {self.velocity:.0%}, acceleration {self.acceleration:.0%}, jerk {self.jerk:.0%}, "
                f"position {self.position:.0%} of its range to the limit"
                + ("" if self.ok else "; VIOLATIONS: " + "; ".join(self.violations[:5])))


def check_stream(t, q, qd, tau_sent, limits: CommandLimits, joint_names=None) -> StreamCheck:
    """Check a stream of ``T`` cycles against ``limits``: times ``t`` (T,) [s], positions ``q``
    and velocities ``qd`` (T, nv), torques sent ``tau_sent`` (T, nv) [N m, without the robot's
    own gravity]. Accelerations and jerks are differences of the measured velocities over the
    logged times (a measured signal: noisy on a real robot, where the robot itself checks its
    commanded motion, not this); torque rates are differences of the commands sent.

    Returns a `StreamCheck`; ``violations`` names joint, quantity, worst value and limit."""
    t = np.asarray(t, dtype=float)
    q, qd, tau = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, tau_sent))
    names = list(joint_names) if joint_names is not None else [f"joint {i}" for i in range(q.shape[1])]
    lo, hi = np.asarray(limits.q_lower), np.asarray(limits.q_upper)
    out = []

    def worst(name, values, limit, unit):
        if values.size == 0:
            return 0.0
        ratio = np.max(np.abs(values), axis=0) / np.asarray(limit)
        for j in np.flatnonzero(ratio > 1.0 + 1e-9):
            out.append(f"{names[j]} {name} {np.max(np.abs(values[:, j])):.4g} {unit} > {np.asarray(limit)[j]:.4g}")
        return float(np.max(ratio))

    # position: how far into its half-range each joint went, 1.0 = on the limit
    centre, half = (hi + lo) / 2, (hi - lo) / 2
    pos = np.max(np.abs(q - centre), axis=0) / half
    for j in np.flatnonzero(pos > 1.0):
        out.append(f"{names[j]} position {q[np.argmax(np.abs(q[:, j] - centre[j])), j]:.4g} rad outside "
                   f"[{lo[j]:.4g}, {hi[j]:.4g}]")
    dt = np.diff(t)[:, None] if t.shape[0] > 1 else np.ones((0, 1))
    dt = np.where(dt > 0, dt, np.nan)
    ddq = np.diff(qd, axis=0) / dt
    dddq = np.diff(ddq, axis=0) / dt[1:] if ddq.shape[0] > 1 else np.zeros((0, q.shape[1]))
    dtau = np.diff(tau, axis=0) / dt
    check = StreamCheck(
        samples=int(q.shape[0]), position=float(np.max(pos)),
        velocity=worst("velocity", qd, limits.dq_max, "rad/s"),
        acceleration=worst("acceleration", np.nan_to_num(ddq), limits.ddq_max, "rad/s^2"),
        jerk=worst("jerk", np.nan_to_num(dddq), limits.dddq_max, "rad/s^3"),
        torque=worst("torque", tau, limits.tau_max, "N m"),
        torque_rate=worst("torque rate", np.nan_to_num(dtau), limits.dtau_max, "N m/s"),
        violations=out)
    return check
