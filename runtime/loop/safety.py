"""Safety of the loop: a state or torque that is not finite, and the measured state against the limits.

`finite` guards the tick against NaN/inf. `LimitWatch` watches what the robot *does*, not what
the controller commands: the limits inside the solve (runtime/control/limits.py) bound the
commanded accelerations for the controller's model, and a plant that differs from that model
(an unmodelled payload, a contact impulse, a force law that presses beyond what the torques
can balance) can still carry a joint past its box or its speed. The watch turns that into a
fault of the tick, so the runtime goes to the safe hold in the tick that measured it.

Violations, per joint ``i`` of the robot's own limits (the URDF's: a skill's tighter
``limits:`` are the controller's business):

* velocity: ``|q̇_i| > (1 + qd_margin) q̇max_i`` at once, or ``|q̇_i| > q̇max_i`` for ``grace``
  consecutive ticks (a contact impulse may overshoot briefly, and the solve brakes it back at
  the braking rate; a joint that stays beyond is carried by something the model lacks);
* position: the distance outside the box, ``d_i = max(q_i − q_hi_i, q_lo_i − q_i, 0)``,
  exceeds what is allowed, ``a_i``: ``a_i`` starts at ``d_i(t0) + q_margin`` (a run that
  starts outside its box is brought back at the braking rate, not faulted) and ratchets
  down, ``a_i ← min(a_i, d_i + q_margin)``, so a joint may come back but never go further
  out than ``q_margin`` beyond the closest it has been.
"""
from __future__ import annotations

import math

import numpy as np

from ..control import compiled as _compiled

# the finite check and the watch in one compiled call (runtime/control/core/bind_loop.cpp), when built
_StateWatch = getattr(_compiled._core, "StateWatch", None)

__all__ = ["finite", "LimitWatch", "GRACE", "Q_MARGIN", "QD_MARGIN"]

Q_MARGIN = 0.01  # [rad] beyond the position box (the solve keeps 1e-6 inside; contact may push a few mrad)
# [-] relative, beyond the velocity limit at once: a contact impulse overshoots for a tick or two
# (the T-ball bat hitting the ball: 1.104x for 2 ticks); what stays beyond is caught by GRACE
QD_MARGIN = 0.25
GRACE = 0.008  # [s] beyond the velocity limit at all for this long is a violation (the 10 ms, less a margin)


def finite(*arrays: np.ndarray) -> bool:
    """All entries finite? One dot product per array: NaN and inf propagate into it (an entry
    above ~1e154 also reads as non-finite, which no robot state is)."""
    for a in arrays:
        if not math.isfinite(a @ a):
            return False
    return True


class LimitWatch:
    """The measured ``(q, q̇)`` against a robot's joint limits (see the module docstring).

    Parameters
    ----------
    limits : JointLimits
        ``q_lower``, ``q_upper`` (nv,) [rad or m], ``qd_max`` (nv,) [rad/s]; ``±inf`` = unwatched.
    q_margin : float
        [rad or m] a joint may go this far beyond the closest it has been to its box.
    qd_margin : float
        [-] a joint may exceed its velocity limit by this fraction, for fewer than ``grace`` ticks.
    grace : int
        Ticks a joint may stay beyond its velocity limit (within the margin).
    """

    def __init__(self, limits, q_margin: float = Q_MARGIN, qd_margin: float = QD_MARGIN, grace: int = 8):
        if not (math.isfinite(q_margin) and q_margin >= 0 and math.isfinite(qd_margin) and qd_margin >= 0):
            raise ValueError(f"LimitWatch margins must be finite and >= 0, got {q_margin!r}, {qd_margin!r}")
        self.names = list(limits.joint_names)
        self.lo = np.array(limits.q_lower, dtype=float)
        self.hi = np.array(limits.q_upper, dtype=float)
        self.qd_limit = np.array(limits.qd_max, dtype=float)
        self.qd_max = self.qd_limit * (1.0 + qd_margin)
        self.q_margin = float(q_margin)
        self.qd_margin = float(qd_margin)
        self.grace = int(grace)
        self._out = np.zeros(len(self.names))
        # the per-tick state, in place (the compiled `watch_state` updates it): allowed distance
        # outside the box [rad or m] and consecutive ticks beyond the velocity limit, per joint
        self._allowed = np.full(len(self.names), self.q_margin)
        self._over_n = np.zeros(len(self.names), dtype=np.int64)
        # the compiled call with these arrays bound once (its two arguments are the state)
        self._compiled = (_StateWatch(self.lo, self.hi, self.qd_limit, self.qd_max, self._allowed, self._over_n,
                                      self.q_margin, self.grace).state
                          if _StateWatch is not None else None)

    def outside(self, q: np.ndarray) -> np.ndarray:
        """Distance of each joint outside its position box, (nv,) [rad or m], 0 inside."""
        out = self._out
        np.subtract(q, self.hi, out=out)
        np.maximum(out, self.lo - q, out=out)
        np.maximum(out, 0.0, out=out)
        return out

    def rebase(self, q: np.ndarray, grace: bool = True) -> None:
        """Allow each joint ``q_margin`` beyond where it is now (a start, a restart, a fault);
        ``grace``: the velocity grace starts again (not at a fault: a joint still beyond its
        limit inside the hold stays a violation)."""
        np.add(self.outside(q), self.q_margin, out=self._allowed)
        if grace:
            self._over_n.fill(0)

    def state(self, q: np.ndarray, qd: np.ndarray) -> int:
        """The tick's one look at the measured state: -1 when ``q`` or ``q̇`` is not finite
        (`finite`'s rule; nothing else is done then), 0 when it is inside what is allowed, else
        a violation code for `message`; the allowed distances are lowered (ratchet) and the
        ticks beyond the velocity limit counted. One compiled call (bind_loop.cpp) when the core
        is built, else the same rules on Python floats."""
        compiled = self._compiled
        if compiled is not None:
            return compiled(q, qd)
        if not finite(q, qd):
            return -1
        return self._state_py(q, qd)

    def _state_py(self, q: np.ndarray, qd: np.ndarray) -> int:
        """`state` for a finite state on Python floats (one pass over the joints): the reference
        of the compiled ``watch_state``."""
        qs, vs = q.tolist(), qd.tolist()
        lo, hi = self.lo.tolist(), self.hi.tolist()
        lim, vmax = self.qd_limit.tolist(), self.qd_max.tolist()
        allowed, over = self._allowed.tolist(), self._over_n.tolist()
        margin, grace = self.q_margin, self.grace
        fast_i = far_i = -1
        for i in range(len(qs)):
            v = abs(vs[i])
            if v > lim[i]:
                over[i] += 1
                if fast_i < 0 and (v > vmax[i] or over[i] >= grace):
                    fast_i = i
            else:
                over[i] = 0
            x = qs[i]
            d = x - hi[i] if x > hi[i] else (lo[i] - x if x < lo[i] else 0.0)
            if far_i < 0 and d > allowed[i]:
                far_i = i
            if d + margin < allowed[i]:
                allowed[i] = d + margin
        self._allowed[:] = allowed
        self._over_n[:] = over
        if fast_i >= 0:
            return 1 + fast_i
        return 1 + len(qs) + far_i if far_i >= 0 else 0

    def message(self, code: int, q: np.ndarray, qd: np.ndarray) -> str:
        """The line of a violation `state` returned ``code`` (> 0) for at ``(q, q̇)``: the first
        joint that is too fast, else the first one too far out, its value and its limit."""
        n = len(self.names)
        if code <= n:
            i = code - 1
            v = abs(float(qd[i]))
            return (f"{self.names[i]} velocity {qd[i]:.4g} rad/s beyond its limit ±{self.qd_limit[i]:.4g} "
                    + (f"(+{self.qd_margin:.0%})" if v > self.qd_max[i] else f"for {int(self._over_n[i])} ticks"))
        i = code - 1 - n
        x = float(q[i])
        d = x - self.hi[i] if x > self.hi[i] else (self.lo[i] - x if x < self.lo[i] else 0.0)
        # its allowed distance was not lowered this tick: d > allowed, so d + margin is not below it
        return (f"{self.names[i]} position {q[i]:.4g} is {d:.4g} outside its limits "
                f"[{self.lo[i]:.4g}, {self.hi[i]:.4g}] (allowed: {float(self._allowed[i]):.4g})")

    def check(self, q: np.ndarray, qd: np.ndarray) -> str:
        """"" if ``(q, q̇)`` is inside what is allowed, else one line naming the first joint
        that is not, its value and its limit (`message`); then lowers the allowed distances
        (ratchet), as `state` does. A state that is not finite is not judged: "not finite"."""
        code = self.state(q, qd)
        if code > 0:
            return self.message(code, q, qd)
        return "" if code == 0 else "q or qd not finite"

    @property
    def allowed(self) -> np.ndarray:
        """How far each joint may be outside its box now, (nv,) [rad or m] (a copy)."""
        return self._allowed.copy()
