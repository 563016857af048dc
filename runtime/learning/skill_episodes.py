"""Skill environments for learners: a skill file as a `motorik.learners.Episodes`.

A learner sees only parameter vectors and returns (README.md, "Layout": a learner never imports the
runtime). `SkillEpisodes` is the object the runtime hands it: each row of ``thetas`` is
written into a fresh copy of the skill (its learnable switch phases and, optionally, the
DMP weights of named primitives), the skill runs in fast mode on its robot through the
real `Runtime` (DART plant, Pinocchio model; no Zenoh, no log), and one return comes back
per row (proposal 2.3.1.2, Fig. 2.3: transitions at learned phase values).

Parameter vector, in this fixed order (``SkillEpisodes.names``):

1. the skill's learnable parameters in declaration order (``Skill.parameters``: the
   ``learnable:`` block first, then ``learn(...)`` calls in the order they appear);
2. for each primitive named in ``primitives=`` (in the order given): its DMP weights
   ``dmp.theta`` (flat layout ``theta[d * n_basis + j]``, units of the primitive's space,
   an offset of the attractor point), named ``"<primitive>.theta[<i>]"``.

Every row is clipped to the bounds (``SkillEpisodes.low``/``high``: the learnable's
``low``/``high``, ``±RewardSpec.weight_bound`` for weights) before it runs: exploration
noise may leave the box, the skill never sees a value outside it.

The return (higher is better), `SkillReward`, per episode::

    R = − w_time · T
        − w_via    · Σ_{i ∈ top level} min_t d_i(t)²        (missed goals, the salesman's cities [m² | rad²])
        − w_end    · Σ_{i active at the end} d_i(T_end)²   (the goals missed where the episode ends)
        − w_error  · ∫ Σ_{i ∈ top level} e_i(t)² dt        (top-priority tracking error [m² s | rad² s])
        − w_acc    · ∫ |q̈(t)|² dt                           (joint acceleration [rad²/s³])
        − w_torque · ∫ |u(t)|² dt                           (commanded torque [N² m² s])
        − fault_penalty       (a fault: safe hold; T = max_duration)
        − unfinished_penalty  (not done within max_duration; T = max_duration)

T [s] is the simulated time at which the skill reports done (a final mode/marking reached
and its primitives finished). The "top level" at a tick is the set of active primitives
with the smallest priority number. The goal terms cover the whole goal of every discrete
primitive of the highest priority (smallest number), whatever its space (issue 23):
``d_i`` is its distance to its DMP goal ``g_i`` as of its last tick active,

    joints       d² = |q_J − g|²                           [rad²]
    position     d² = |x − g|²                             [m²]
    orientation  d² = θ²,  θ = ∠(R, exp(g))                [rad²]  (the goal chart's angle)
    pose         d² = |x − g_x|² + θ²                      [m² + rad²: 1 mm weighs as 1 mrad]

with ``x``, ``R`` the frame's position and orientation (the robot's forward kinematics at the
record's ``q``). The closest approach runs from the primitive's first activation to the end of
the episode: it is what makes switching early a trade-off (a stroke or a turn cut short blends
into the next one and passes its goal at a distance: co-articulation, Fig. 2.3); the end term
is the distance of the primitives active at the last tick. `SkillReward.explain` says all of
this for one skill (``motorik learn --explain``). q̈ is the finite difference of the simulated
joint velocity over one tick (what the plant actually did, not the solver's wish).

Determinism: fast mode computes the same records as real time and never reads the wall
clock; every evaluation builds a new plant from the same initial state and re-loads the
skill from its source, so equal parameter vectors give bit-identical returns, serially or
in any number of worker processes.
"""
from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from motorik.learners import LearnerError, ProcessPoolEpisodes, SerialEpisodes

from ..loop.config import RuntimeConfig
from ..loop.tick import Runtime
from .rollout import Rollout

__all__ = ["SkillReward", "EpisodeResult", "SkillRollout", "SkillEpisodes", "SkillEpisodesError"]


class SkillEpisodesError(LearnerError):
    """Bad input to a skill environment (wrong theta shape, unknown primitive, bad reward
    field). A `LearnerError`, so learners and the CLI treat it alike."""


@dataclass
class SkillReward:
    """Weights of the episode return (see the module docstring for the formula).

    Attributes
    ----------
    w_time : float
        Cost per second until the skill is done [1/s].
    w_via : float
        Cost per unit of squared closest approach to each top-priority primitive's goal
        [1/m² for a frame position, 1/rad² for joints and orientations; a pose sums both].
    w_end : float or None
        Cost per unit of squared distance to their goals of the top-priority primitives active
        when the episode ends [same units as ``w_via``]; None (default): ``w_via``.
    w_error : float
        Cost per unit of ∫ (top-priority tracking error)² dt [1/(m² s)].
    w_acc : float
        Cost per unit of ∫ |q̈|² dt [s³/rad²]: smoothness.
    w_torque : float
        Cost per unit of ∫ |u|² dt [1/(N² m² s)] (0: off; includes gravity torques).
    fault_penalty : float
        Added cost when the runtime faults (safe hold); the time term then counts ``max_duration``.
    unfinished_penalty : float
        Added cost when the skill is not done within ``max_duration``.
    weight_bound : float
        DMP weights are clipped to ``[-weight_bound, weight_bound]`` [units of the space].
    """

    w_time: float = 1.0
    w_via: float = 1000.0
    w_end: float | None = None
    w_error: float = 100.0
    w_acc: float = 1e-3
    w_torque: float = 0.0
    fault_penalty: float = 100.0
    unfinished_penalty: float = 50.0
    weight_bound: float = 0.5

    def __post_init__(self):
        if self.w_end is None:  # a goal missed at the end weighs as one passed at a distance
            self.w_end = self.w_via
        for k, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0):
                raise SkillEpisodesError(f"SkillReward.{k}: expected a finite number >= 0, got {v!r}")

    def explain(self, rollout: "SkillRollout", first: "EpisodeResult | None" = None) -> str:
        """The return of ``rollout``'s skill term by term: each term's weight, what it measures
        and which primitives it covers (the goal terms name each primitive's space and units);
        with ``first``, the terms of that episode too. Lines of text (``motorik learn --explain``)."""
        goals = rollout.goal_spaces()
        out = [f"reward of skill '{rollout.skill_name}' on {rollout.robot_name} (higher is better; episodes up to "
               f"{rollout.max_duration:g} s):",
               "  R = - w_time T - w_via goal_sq - w_end end_sq - w_error error_sq - w_acc acc_sq - w_torque torque_sq"
               " [- fault_penalty | - unfinished_penalty]"]

        def w(v):
            return f"{v:g}" if v else "0 (off)"
        out.append(f"  w_time     = {w(self.w_time):>9} /s     T: the time until the skill is done [s] "
                   f"(max_duration on a fault or when not done)")
        out.append(f"  w_via      = {w(self.w_via):>9}        goal_sq: closest approach² to the goal of each "
                   f"top-priority discrete primitive, summed:")
        for name, kind, where in goals:
            out.append(f"      {name}: {_GOAL_UNITS[kind].format(where=where)}")
        if not goals:
            out.append("      (none: the skill's top priority has no discrete primitive)")
        out.append(f"  w_end      = {w(self.w_end):>9}        end_sq: the same distance² at the end of the "
                   f"episode, of those active then")
        out.append(f"  w_error    = {w(self.w_error):>9}        error_sq: ∫ top-level tracking error² dt "
                   f"[m² s | rad² s]")
        out.append(f"  w_acc      = {w(self.w_acc):>9}        acc_sq: ∫ |q̈|² dt [rad²/s³]")
        out.append(f"  w_torque   = {w(self.w_torque):>9}        torque_sq: ∫ |u|² dt [N² m² s]")
        out.append(f"  fault_penalty = {self.fault_penalty:g}, unfinished_penalty = {self.unfinished_penalty:g}")
        if first is not None:
            out.append(f"initial episode ({', '.join(f'{k}={v:.4g}' for k, v in first.params.items()) or 'as written'}): "
                       f"return {first.ret:.6g}" + (f", FAULT {first.fault}" if first.fault else "")
                       + ("" if first.done or first.fault else ", not done"))
            for label, weight, value in (("time", self.w_time, first.t_done), ("goal", self.w_via, first.via_sq),
                                         ("end", self.w_end, first.end_sq), ("error", self.w_error, first.error_sq),
                                         ("acc", self.w_acc, first.acc_sq), ("torque", self.w_torque, first.torque_sq)):
                out.append(f"  {label:<7} {value:12.6g}  x {weight:<8g} = {-weight * value:12.6g}")
            for name, g in first.goals.items():
                end = first.end.get(name)
                out.append(f"  goal of {name}: closest " + _goal_text(g)
                           + ("" if end is None else "; at the end " + _goal_text(end)))
        return "\n".join(out)


@dataclass
class EpisodeResult:
    """What one episode did, term by term (``ret`` is what the learner gets).

    ret : return [-]; t_done : simulated time when done, or ``max_duration`` [s];
    done, fault : outcome (fault = the runtime's reason or ""); via_sq : Σ closest approach²
    to the top-priority goals [m² | rad²], ``via`` per primitive; end_sq : Σ distance² to their
    goals at the end of the primitives active then, ``end_via`` per primitive; error_sq : ∫
    top-level e² dt [m² s]; acc_sq : ∫ |q̈|² dt [rad²/s³]; torque_sq : ∫ |u|² dt [N² m² s];
    ticks : int; params : {name: value applied (after clipping)}; goals / end : per primitive,
    its distance at the closest approach / at the end, by part: ``{"dist": m or rad (joints),
    "angle": rad}`` (the parts its space has).
    """

    ret: float
    t_done: float
    done: bool
    fault: str
    via_sq: float
    via: dict
    error_sq: float
    acc_sq: float
    torque_sq: float
    ticks: int
    params: dict = field(default_factory=dict)
    end_sq: float = 0.0
    end_via: dict = field(default_factory=dict)
    goals: dict = field(default_factory=dict)
    end: dict = field(default_factory=dict)


# what a goal term measures, by the primitive's space (SkillReward.explain)
_GOAL_UNITS = {
    "joints": "joints {where}: |q - g|² [rad²]",
    "position": "{where} position: |x - g|² [m²]",
    "orientation": "{where} orientation: θ² [rad²], θ the angle from the frame's orientation to exp(g) (the goal chart's)",
    "pose": "{where} pose: |x - g_x|² [m²] + θ² [rad²] (1 mm weighs as 1 mrad)",
}


_PART_TEXT = {"distance": "distance {:.4g} m", "joints": "distance {:.4g} rad", "angle": "angle {:.4g} rad"}


def _goal_text(parts: dict) -> str:
    """``{"distance": m, "joints": rad, "angle": rad}`` (the parts a space has) as words."""
    return ", ".join(_PART_TEXT[k].format(v) for k, v in parts.items())


class _Goal:
    """One top-priority discrete primitive's goal term: its space and its DMP (goal read live).

    ``kind``: "joints", "position", "orientation" or "pose"; ``where``: the joint indices
    (k,) or the frame's name; ``pos``: the DMP dimensions of its space (channels aside)."""

    __slots__ = ("name", "kind", "where", "dmp", "pos", "_key", "_R")

    def __init__(self, name, kind, where, dmp):
        self.name, self.kind, self.where, self.dmp = name, kind, where, dmp
        kinds = getattr(dmp, "channel_kinds", None)
        self.pos = None if not kinds else np.flatnonzero(np.asarray(kinds) == "position")
        self._key = None
        self._R = None

    def goal(self) -> np.ndarray:
        g = np.asarray(self.dmp.g, float)
        return g.copy() if self.pos is None else g[self.pos]

    def rotation(self, g_ori) -> np.ndarray:
        """exp(g) (3, 3) of the goal orientation, kept until the goal changes."""
        key = tuple(g_ori.tolist())
        if key != self._key:
            from motorik.primitives.rotations import matrix_from_rotvec

            self._R, self._key = matrix_from_rotvec(np.asarray(g_ori, float)), key
        return self._R

    def parts(self, model, q, g) -> dict:
        """Its distance to the goal ``g`` at the joint positions ``q``, by part (EpisodeResult.goals)."""
        if self.kind == "joints":
            d = q[self.where] - g
            return {"joints": math.sqrt(float(d @ d))}
        out = {}
        if self.kind in ("position", "pose"):
            d = model.frame_position(q, self.where) - g[:3]
            out["distance"] = math.sqrt(float(d @ d))
        if self.kind in ("orientation", "pose"):
            R = model.frame_rotation(q, self.where)
            G = self.rotation(g[3:6] if self.kind == "pose" else g[:3])
            c = (float(np.einsum("ij,ij->", G, R)) - 1.0) * 0.5  # cos θ = (tr(Gᵀ R) − 1) / 2
            out["angle"] = math.acos(1.0 if c > 1.0 else (-1.0 if c < -1.0 else c))
        return out


def _sq(parts: dict) -> float:
    return sum(v * v for v in parts.values())


class _Accumulator:
    """Per-tick integrals and closest approaches for the return (the Runtime's ``on_record``).

    ``via``: [_Goal] of the top-priority discrete primitives. Distances come from the model's
    forward kinematics at the record's ``q`` (`RobotModel.frame_position/frame_rotation`), not
    from its cached terms: the compiled path does not compute the Python model every tick.
    """

    __slots__ = ("dt", "prio", "model", "via", "goal", "via_min", "via_parts", "last", "last_active", "error_sq",
                 "acc_sq", "torque_sq", "qd_prev", "fault", "done", "t_done", "ticks")

    def __init__(self, dt: float, prio: dict[str, int], model, via):
        self.dt, self.prio, self.model, self.via = dt, prio, model, via
        self.goal: dict[str, np.ndarray] = {}
        self.via_min: dict[str, float] = {}
        self.via_parts: dict[str, dict] = {}
        self.last: dict[str, dict] = {}  # this tick's distance by part, per primitive with a goal
        self.last_active: set = set()
        self.error_sq = self.acc_sq = self.torque_sq = 0.0
        self.qd_prev = None
        self.fault = ""
        self.done = False
        self.t_done = math.nan
        self.ticks = 0

    def __call__(self, r) -> None:
        dt = self.dt
        self.ticks += 1
        if r.fault:
            self.fault = r.fault
            return
        active = {n for n, _ in r.active}
        self.last_active = active
        if r.active:
            top = self.prio[r.active[0][0]]
            e2 = 0.0
            for name, _ in r.active:
                if self.prio[name] != top:
                    break  # active is sorted highest priority first
                e = r.errors.get(name, 0.0)
                if math.isfinite(e):
                    e2 += e * e
            self.error_sq += e2 * dt
            for goal in self.via:
                if goal.name in active:
                    self.goal[goal.name] = goal.goal()
        for goal in self.via:
            g = self.goal.get(goal.name)
            if g is None:
                continue
            parts = self.last[goal.name] = goal.parts(self.model, r.q, g)
            d2 = _sq(parts)
            if d2 < self.via_min.get(goal.name, math.inf):
                self.via_min[goal.name] = d2
                self.via_parts[goal.name] = parts
        qd = r.qd
        if self.qd_prev is not None:
            a = qd - self.qd_prev
            self.acc_sq += float(a @ a) / dt  # |Δq̇/dt|² dt
        self.qd_prev = qd.copy()
        self.torque_sq += float(r.u @ r.u) * dt
        if r.done and not self.done:
            self.done = True
            self.t_done = r.t + dt  # the tick that reports done ends at t + dt

    def end(self) -> dict[str, dict]:
        """The distance by part of the goal primitives active at the last tick (EpisodeResult.end)."""
        return {n: p for n, p in self.last.items() if n in self.last_active}


# one robot per process: a worker loads it on its first episode and keeps it
_ROBOTS: dict[str, Any] = {}


def _robot(name: str):
    robot = _ROBOTS.get(name)
    if robot is None:
        from motorik.robots import load_robot

        robot = _ROBOTS[name] = load_robot(name)
    return robot


class SkillRollout(Rollout):
    """One episode of a skill for a parameter vector: a picklable callable.

    ``rollout(theta (P,), rng=None) -> float`` (the signature `SerialEpisodes` and
    `ProcessPoolEpisodes` expect; ``rng`` is unused: episodes are deterministic).
    Pickles as the skill source plus options; a worker process loads its own robot.

    Parameters
    ----------
    skill : str | os.PathLike | motorik.tasks.Skill
        A skill file or a loaded skill (its ``source`` is re-loaded for every episode, so
        the runtime's stepping of the DMPs never leaks from one episode into the next).
    primitives : sequence of str
        Primitives whose DMP weights are appended to the parameter vector.
    reward : SkillReward
    max_duration : float
        Simulated time limit of an episode [s].
    dt : float
        Tick period [s].
    metric : str
        Gauss metric (`RuntimeConfig.metric`).
    q0 : (nv,) array, optional
        Initial joint positions (default: the robot's rest posture).
    """

    error = SkillEpisodesError

    def __init__(self, skill, *, primitives: Sequence[str] = (), reward: SkillReward | None = None,
                 max_duration: float = 20.0, dt: float = 1e-3, metric: str = "M^-2", q0=None):
        from motorik.tasks import Skill, load_skill

        if isinstance(skill, Skill):
            sk = skill
        elif isinstance(skill, (str, os.PathLike)):
            sk = load_skill(skill)
        else:
            raise SkillEpisodesError(f"skill: expected a skill file path or a motorik.tasks.Skill, got {type(skill).__name__}")
        self._bind_source(sk)
        self.reward = reward if reward is not None else SkillReward()
        if not isinstance(self.reward, SkillReward):
            raise SkillEpisodesError(f"reward: expected a SkillReward, got {type(self.reward).__name__}")
        if not (isinstance(max_duration, (int, float)) and math.isfinite(max_duration) and max_duration > 0):
            raise SkillEpisodesError(f"max_duration: expected a positive time in seconds, got {max_duration!r}")
        self.max_duration = float(max_duration)
        self.config = RuntimeConfig(dt=dt, metric=metric, realtime=False)
        self.q0 = None if q0 is None else np.asarray(q0, float).copy()
        self.init_params = dict(sk.parameters)
        wb = self.reward.weight_bound
        weights = []
        for p in primitives:
            spec = sk.primitives.get(p)
            if spec is None:
                raise SkillEpisodesError(f"primitives (--weights): skill '{sk.name}' has no primitive {p!r}; it has: {', '.join(sk.primitives)}")
            weights.append((p, np.clip(np.asarray(spec.dmp.theta, float), -wb, wb), -wb, wb))
        self._bind_layout(sk, weights, f"skill '{sk.name}' ({sk.file}): nothing to learn: no 'learnable:' parameters "
                                       f"and no primitives given whose DMP weights to learn (primitives= / --weights)")
        self._prio = {n: int(s.priority) for n, s in sk.primitives.items()}

    def run(self, theta) -> EpisodeResult:
        """Run one episode for ``theta`` (P,) and return every term of the return."""
        th = self.clip(self.check_theta(theta))
        sk = self.skill(th)
        robot = _robot(self.robot_name)
        via = [_Goal(name, kind, where, sk.primitives[name].dmp) for name, kind, where in self.goal_spaces(sk)]
        acc = _Accumulator(self.config.dt, self._prio, robot.model, via)
        rt = Runtime(sk, robot, config=self.config, q0=self.q0, on_record=acc)
        # a fault leaves the runtime in safe hold until restarted: ticking on would only add hold time
        rt.run(self.max_duration, until_done=True, should_stop=lambda: bool(acc.fault))
        rw = self.reward
        failed = bool(acc.fault) or not acc.done
        T = self.max_duration if failed else acc.t_done
        via_sq = float(sum(acc.via_min.values()))
        end = acc.end()
        end_via = {n: _sq(p) for n, p in end.items()}
        end_sq = float(sum(end_via.values()))
        cost = (rw.w_time * T + rw.w_via * via_sq + rw.w_end * end_sq + rw.w_error * acc.error_sq + rw.w_acc * acc.acc_sq
                + rw.w_torque * acc.torque_sq)
        if acc.fault:
            cost += rw.fault_penalty
        elif not acc.done:
            cost += rw.unfinished_penalty
        ret = -cost
        if not math.isfinite(ret):
            # a diverging episode (inf integrals) must still give the learner a finite, bad return
            ret = -(rw.w_time * self.max_duration + rw.fault_penalty + rw.unfinished_penalty) * 10.0
        return EpisodeResult(float(ret), float(T), acc.done and not acc.fault, acc.fault, via_sq, dict(acc.via_min),
                             acc.error_sq, acc.acc_sq, acc.torque_sq, acc.ticks, dict(zip(self.names, th.tolist())),
                             end_sq, end_via, dict(acc.via_parts), end)

    def goal_spaces(self, sk=None) -> list[tuple[str, str, Any]]:
        """The goal terms: ``[(primitive, kind, where)]`` for every discrete primitive of the top
        priority, ``kind`` "joints" (``where`` its indices (k,)), "position", "orientation" or
        "pose" (``where`` its frame); ``sk`` defaults to the skill as written."""
        sk = self.skill() if sk is None else sk
        top = min(self._prio.values())
        out = []
        for name, spec in sk.primitives.items():
            space = spec.space
            if spec.priority != top or spec.kind != "discrete":
                continue
            if hasattr(space, "indices"):
                out.append((name, "joints", np.asarray(space.indices, int)))
            else:
                kind = "pose" if (space.position and space.orientation) else ("position" if space.position else "orientation")
                out.append((name, kind, space.frame))
        return out

class RolloutEpisodes:
    """The `motorik.learners.Episodes` face over a rollout (``rollout.names/low/high/theta0/
    n_params/clip/skill_name``) and an inner engine (``_inner``: serial, process pool, Ray).

    ``evaluate`` checks what the learner hands over (shape (B, P), finite) and raises the
    subclass's ``error``; the rest is the rollout's layout and the engine's batch counter.
    """

    returns_only = True
    error: type = SkillEpisodesError

    # the layout, from the rollout
    names = property(lambda self: self.rollout.names)
    low = property(lambda self: self.rollout.low)
    high = property(lambda self: self.rollout.high)
    theta0 = property(lambda self: self.rollout.theta0)
    n_params = property(lambda self: self.rollout.n_params)

    def clip(self, theta) -> np.ndarray:
        """``theta`` (P,) or (B, P) clipped to the bounds."""
        return self.rollout.clip(theta)

    @property
    def batch_index(self) -> int:
        """Batches evaluated so far (saved and restored by `LearningSession` on resume)."""
        return self._inner.batch_index

    @batch_index.setter
    def batch_index(self, v: int) -> None:
        self._inner.batch_index = int(v)

    def evaluate(self, thetas) -> np.ndarray:
        """Returns (B,) for ``thetas`` (B, P), each row clipped to the bounds first.

        Raises
        ------
        error (the subclass's)
            ``thetas`` not (B, P) with this skill's P, or not finite.
        """
        th = np.asarray(thetas, float)
        if th.ndim != 2 or th.shape[1] != self.n_params or th.shape[0] < 1:
            raise self.error(f"thetas: expected shape (B, {self.n_params}) for parameters "
                                     f"[{', '.join(self.names)}] of skill '{self.rollout.skill_name}', got shape {th.shape}")
        if not np.all(np.isfinite(th)):
            raise self.error("thetas: expected finite values (a NaN or inf came from the learner)")
        return self._inner.evaluate(self.clip(th))

    def close(self) -> None:
        """Stop the worker processes (no-op when serial)."""
        if hasattr(self._inner, "close"):
            self._inner.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SkillEpisodes(RolloutEpisodes):
    """A skill file as `motorik.learners.Episodes`: ``evaluate(thetas (B, P)) -> returns (B,)``.

    Parameters
    ----------
    skill : str | os.PathLike | motorik.tasks.Skill
    primitives : sequence of str
        Also learn these primitives' DMP weights (appended after the learnables).
    reward : SkillReward
    max_duration : float
        Episode time limit [s] (simulated).
    dt, metric, q0 : passed to the `Runtime` (see `SkillRollout`).
    workers : int
        1: episodes run in this process (`SerialEpisodes`); > 1: in that many worker
        processes (`ProcessPoolEpisodes`; use as a context manager or call `close`).
        Returns are identical either way.
    seed : int
        Root of the per-rollout streams of `SerialEpisodes` (unused by the deterministic
        episodes; kept so resumed sessions stay aligned).

    Attributes
    ----------
    names : list of str (P,)
        Parameter names in vector order; ``low``, ``high`` (P,) bounds; ``theta0`` (P,) the
        skill's initial values; ``rollout``: the `SkillRollout` (``.run(theta)`` gives the terms).
    """

    error = SkillEpisodesError

    def __init__(self, skill, *, primitives: Sequence[str] = (), reward: SkillReward | None = None,
                 max_duration: float = 20.0, dt: float = 1e-3, metric: str = "M^-2", q0=None,
                 workers: int = 1, seed: int = 0):
        self.rollout = SkillRollout(skill, primitives=primitives, reward=reward, max_duration=max_duration,
                                    dt=dt, metric=metric, q0=q0)
        if not (isinstance(workers, int) and workers >= 1):
            raise SkillEpisodesError(f"workers: expected an integer >= 1, got {workers!r}")
        self.workers = workers
        if workers == 1:
            self._inner = SerialEpisodes(self.rollout, returns_only=True, seed=seed)
        else:
            self._inner = ProcessPoolEpisodes(self.rollout, returns_only=True, seed=seed, workers=workers)

