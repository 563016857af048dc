"""Joint limits as the highest priority: position, velocity and torque bounds for one tick.

`JointLimits` holds the robot's box (from the URDF, tightened by a skill's ``limits:``) and
turns it, every tick, into bounds the Gauss solver enforces above every task:

* torque: ``−τ_max ≤ u ≤ τ_max`` (the actuators' hard limit);
* acceleration: ``q̈_lo(q, q̇) ≤ q̈ ≤ q̈_hi(q, q̇)``, the accelerations after which the joint
  can still stop inside its position box with the braking deceleration ``b``, and whose
  velocity stays inside ``±q̇_max``.

The acceleration bound is the discrete-time viability condition of Del Prete, "Joint
Position and Velocity Bounds in Discrete-Time Acceleration/Torque Control of Robot
Manipulators", IEEE RA-L 3(1), 2018, written for the plant's semi-implicit Euler step
(``q̇' = q̇ + Δt q̈``, ``q' = q + Δt q̇'``, which is DART's). With the next velocity ``v' = q̇ +
Δt q̈``, the joint stays viable when it can brake to rest before the limit::

    q + Δt v' + v'² / (2 b) ≤ q_hi   ⇔   v' ≤ b (−Δt + sqrt(Δt² + 2 (q_hi − q) / b))

and symmetrically at ``q_lo``; so ``q̈ ≤ (min(q̇_max, v'_viable) − q̇) / Δt``. Braking at ``b``
keeps the condition true at every later tick (so the box is invariant while the torques
allow ``b``). A joint already outside its box (a start outside, a pushed arm) is brought
back at the limit's own rate: its velocity is driven toward the inward speed
``min(q̇_max, sqrt(2 b d))`` (which comes to rest at the boundary, ``d`` the distance
outside) with at most the braking deceleration per tick.

Why: a clamp after the solve distorts every task's result and knows nothing about where
the joint will be; a bound inside the solve is met exactly and leaves the tasks whatever
freedom is left (runtime/control/gauss.py, Kanoun et al. 2011; Escande, Mansard & Wieber
2014).
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass

import numpy as np

from .errors import RuntimeSetupError

__all__ = ["JointLimits", "LimitBounds", "DEFAULT_BRAKING", "POSITION_MARGIN", "ORIGIN_NAMES"]

DEFAULT_BRAKING = 10.0  # [rad/s²] braking deceleration when neither the robot nor the skill gives one
POSITION_MARGIN = 1e-6  # [rad] the box is shrunk by this much: model vs plant agree to ~1e-8, not exactly

# which bound limits the acceleration of a joint (per side), for the record and the events
FREE, POSITION, VELOCITY, RECOVERY = 0, 1, 2, 3
ORIGIN_NAMES = {POSITION: "position", VELOCITY: "velocity", RECOVERY: "outside position"}


@dataclass
class LimitBounds:
    """This tick's bounds (filled in place by `JointLimits.bounds`, arrays (nv,)).

    ``qdd_lo``/``qdd_hi`` [rad/s²]: acceleration interval; ``u_lo``/``u_hi`` [N m]: torque
    interval; ``origin_lo``/``origin_hi``: which limit sets each acceleration side (POSITION,
    VELOCITY, RECOVERY); ``outside``: joints outside their position box.
    """

    qdd_lo: np.ndarray
    qdd_hi: np.ndarray
    u_lo: np.ndarray
    u_hi: np.ndarray
    origin_lo: np.ndarray
    origin_hi: np.ndarray
    outside: np.ndarray


class JointLimits:
    """The box a robot's joints must stay in, and its per-tick acceleration/torque bounds.

    Parameters
    ----------
    q_lower, q_upper : (nv,) [rad or m]; ``±inf`` = unbounded.
    qd_max : (nv,) [rad/s]; ``inf`` = unbounded.
    tau_max : (nv,) [N m]; ``inf`` = unbounded.
    braking : (nv,) [rad/s²] deceleration the position bound assumes (> 0).
    joint_names : names for messages.
    """

    def __init__(self, q_lower, q_upper, qd_max, tau_max, braking, joint_names):
        self.q_lower = np.array(q_lower, dtype=float)
        self.q_upper = np.array(q_upper, dtype=float)
        self.qd_max = np.array(qd_max, dtype=float)
        self.tau_max = np.array(tau_max, dtype=float)
        self.braking = np.array(braking, dtype=float)
        self.joint_names = list(joint_names)
        nv = len(self.joint_names)
        for name in ("q_lower", "q_upper", "qd_max", "tau_max", "braking"):
            a = getattr(self, name)
            if a.shape != (nv,) or np.isnan(a).any():
                raise RuntimeSetupError(f"limits {name}: expected ({nv},) numbers, got {a!r}", field=name)
        bad = np.flatnonzero(~(self.q_lower < self.q_upper))
        if bad.size:
            i = int(bad[0])
            raise RuntimeSetupError(f"limits: joint '{self.joint_names[i]}' has lower position limit {self.q_lower[i]:g} "
                                    f"not below its upper limit {self.q_upper[i]:g}", joint=self.joint_names[i])
        for name in ("qd_max", "tau_max", "braking"):
            a = getattr(self, name)
            bad = np.flatnonzero(~(a > 0))
            if bad.size:
                i = int(bad[0])
                raise RuntimeSetupError(f"limits {name}: joint '{self.joint_names[i]}' has {a[i]:g}; expected a positive bound",
                                        joint=self.joint_names[i], field=name)
        if not np.isfinite(self.braking).all():
            raise RuntimeSetupError("limits braking: expected finite decelerations", field="braking")
        self.nv = nv
        self._lo_in = self.q_lower + POSITION_MARGIN
        self._hi_in = self.q_upper - POSITION_MARGIN
        self._bounds = LimitBounds(*(np.zeros(nv) for _ in range(4)), np.zeros(nv, dtype=np.int8),
                                   np.zeros(nv, dtype=np.int8), np.zeros(nv, dtype=bool))

    # -- construction ------------------------------------------------------------------
    @classmethod
    def for_robot(cls, model, spec=None, *, braking=None, where: str = "skill") -> tuple["JointLimits", list[str]]:
        """The robot's limits (URDF), tightened by a skill's `LimitsSpec`.

        Returns ``(limits, notes)``: ``notes`` say which joints the URDF gives no limit for
        (and whether the skill supplied one). A skill value wider than the URDF's, a joint
        name the robot lacks, or a list of the wrong length is a RuntimeSetupError at the
        value's file:line:col.
        """
        names = list(model.joint_names)
        nv = len(names)
        lo = np.array(model.q_lower, dtype=float)
        hi = np.array(model.q_upper, dtype=float)
        vmax = np.array(model.qd_max, dtype=float)
        tmax = np.array(model.tau_max, dtype=float)
        # URDF conventions for "no limit": an effort/velocity of 0 (the attribute left out),
        # position limits at ±max double or lower >= upper (continuous joints)
        missing = {"position": ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo) & (np.abs(hi) < 1e100) & (np.abs(lo) < 1e100)),
                   "velocity": ~(np.isfinite(vmax) & (vmax > 0)),
                   "torque": ~(np.isfinite(tmax) & (tmax > 0))}
        lo = np.where(missing["position"], -np.inf, lo)
        hi = np.where(missing["position"], np.inf, hi)
        vmax = np.where(missing["velocity"], np.inf, vmax)
        tmax = np.where(missing["torque"], np.inf, tmax)
        brk = np.full(nv, DEFAULT_BRAKING) if braking is None else np.broadcast_to(np.asarray(braking, float), (nv,)).copy()
        given = {"position": np.zeros(nv, bool), "velocity": np.zeros(nv, bool), "torque": np.zeros(nv, bool)}
        if spec is not None:
            for field_name, arr, kind, tighter in (("lower", lo, "position", lambda new, old: new >= old),
                                                   ("upper", hi, "position", lambda new, old: new <= old),
                                                   ("velocity", vmax, "velocity", lambda new, old: new <= old),
                                                   ("torque", tmax, "torque", lambda new, old: new <= old),
                                                   ("braking", brk, None, None)):
                lv = getattr(spec, field_name)
                if lv is None:
                    continue
                for i, value, loc in _per_joint(lv, names, field_name):
                    if tighter is not None and not tighter(value, arr[i]) and np.isfinite(arr[i]):
                        raise RuntimeSetupError(
                            f"{loc}: limits {field_name} of '{names[i]}' = {value:g} is wider than the robot's "
                            f"{arr[i]:g} (a skill may only tighten the URDF's limits)",
                            file=loc.file, line=loc.line, column=loc.col, joint=names[i], value=value, field=field_name)
                    arr[i] = value
                    if kind is not None:
                        given[kind][i] = True
        notes = []
        for kind, miss in missing.items():
            for i in np.flatnonzero(miss):
                notes.append(f"{where}: the URDF of '{model.name}' gives no {kind} limit for joint '{names[i]}'; "
                             + ("the skill's is used" if given[kind][i] else "it is unbounded"))
        try:
            return cls(lo, hi, vmax, tmax, brk, names), notes
        except RuntimeSetupError as exc:
            raise RuntimeSetupError(f"{where}: {exc}", joint=exc.joint, field=exc.field) from None

    # -- the tick ------------------------------------------------------------------------
    def outside(self, q: np.ndarray) -> np.ndarray:
        """(nv,) bool: joints outside their position box."""
        return (q < self.q_lower) | (q > self.q_upper)

    def bounds(self, q: np.ndarray, qd: np.ndarray, dt: float) -> LimitBounds:
        """This tick's acceleration and torque bounds (module docstring); arrays reused."""
        B = self._bounds
        for side, d, sign, a_out, origin in ((+1, self._hi_in - q, 1.0, B.qdd_hi, B.origin_hi),
                                              (-1, q - self._lo_in, -1.0, B.qdd_lo, B.origin_lo)):
            a, org, inside = self._side(d, sign * qd, dt)
            np.multiply(a, sign, out=a_out)  # the lower side is the mirror image of the upper one
            np.copyto(origin, org)
            if side > 0:
                inside_hi = inside
        np.copyto(B.outside, ~(inside_hi & inside))
        np.negative(self.tau_max, out=B.u_lo)
        np.copyto(B.u_hi, self.tau_max)
        return B

    def _side(self, d: np.ndarray, v: np.ndarray, dt: float):
        """Upper acceleration bound toward a limit at signed distance ``d`` (> 0 inside) for
        velocity ``v`` toward it: ``(bound, origin, inside)``, each (nv,)."""
        b, vmax = self.braking, self.qd_max
        inside = d >= 0.0
        with np.errstate(invalid="ignore"):  # an unbounded joint: inf - inf
            v_viab = b * (np.sqrt(dt * dt + 2.0 * np.maximum(d, 0.0) / b) - dt)
            a = (np.minimum(vmax, v_viab) - v) / dt
            v_back = -np.minimum(vmax, np.sqrt(2.0 * b * np.maximum(-d, 0.0)))  # inward, at rest on the boundary
            a = np.where(inside, a, np.maximum(-b, (v_back - v) / dt))
            a = np.where(np.isnan(a), np.inf, a)
        origin = np.where(~inside, RECOVERY, np.where(vmax <= v_viab, VELOCITY, POSITION)).astype(np.int8)
        return a, origin, inside

    def describe(self, joint: int, side: str, origin: int) -> str:
        """``"panda_joint6 velocity upper"``-style text of an active bound."""
        return f"{self.joint_names[joint]} {ORIGIN_NAMES.get(origin, 'torque')} {side}"


def _per_joint(lv, names: list[str], field_name: str):
    """(index, value, loc) for every joint a LimitValue sets."""
    v = lv.value
    if isinstance(v, dict):
        for name, x in v.items():
            if name not in names:
                loc = lv.locs.get(name, lv.loc)
                close = difflib.get_close_matches(name, names, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise RuntimeSetupError(f"{loc}: limits {field_name}: the robot has no joint '{name}'{hint}; "
                                        f"joints: {', '.join(names)}", file=loc.file, line=loc.line, column=loc.col, joint=name)
            yield names.index(name), float(x), lv.locs.get(name, lv.loc)
    elif isinstance(v, tuple):
        if len(v) != len(names):
            raise RuntimeSetupError(f"{lv.loc}: limits {field_name}: {len(v)} values for a robot with {len(names)} joints",
                                    file=lv.loc.file, line=lv.loc.line, column=lv.loc.col, field=field_name)
        for i, x in enumerate(v):
            yield i, float(x), lv.locs.get(i, lv.loc)
    else:
        for i in range(len(names)):
            yield i, float(v), lv.loc
