"""Episodes of a skill in its world, for learners: ``learning:`` -> `motorik.learners.Episodes`.

A skill with a ``learning:`` block (tasks/learning_spec.py) says what an episode scores and
what may change: its learnable parameters (switch phases, durations, forces) and the DMP
weights of the primitives it names. `WorldRollout` runs one episode for a parameter vector
on the real tick (`WorldRuntime`: DART with contact, Pinocchio, the limit-aware solver) in
fast mode, from rest at ``learning.start``, and returns the reward's return;
`WorldEpisodes` runs batches serially, in worker processes, or on Ray.

Parameter vector (``names``): the learnables in declaration order, then each named
primitive's weights ``dmp.theta`` (flat, ``theta[d * n_basis + j]``). Bounds: the learnables'
``low``/``high``; a weight may move ``± weight_span`` from its value in the file (the
imitation), so exploration is scaled to the demonstration, not to an absolute box.

Rewards (``learning.reward.kind``), each minus ``effort ∫|u|² dt``, ``contact_penalty`` per
second that a listed pair touches and ``limit_penalty`` per second a joint limit binds:

* ``ball_distance``: ``weight`` x the ball's horizontal flight from where it rested to where
  it first lands (along ``direction`` if given). Once the ball has been in free flight for
  ``FREE_FLIGHT`` seconds the landing point is the ballistic one, ``z(t) = r``, and the
  episode stops there (no drag: the simulation has none either);
* ``tumble``: ``weight`` x the box's tip angle (capped at ``angle``) plus ``success_bonus``
  when it ends tipped onto its next face (within ``TUMBLE_TOLERANCE``) and at rest, minus
  ``time`` per second until the skill is done.

A fault (safe hold) ends the episode with ``FAULT_RETURN``. Equal parameter vectors give
bit-identical returns: every episode builds a new world from the skill's source.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from motorik.learners import LearnerError, ProcessPoolEpisodes, SerialEpisodes

from ..loop.config import RuntimeConfig
from .skill_episodes import RolloutEpisodes, _robot  # the Episodes face and the per-process robot
from .rollout import Rollout
from .world_runtime import WorldRuntime

__all__ = ["WorldRollout", "WorldEpisodes", "WorldResult", "weights_source", "FAULT_RETURN"]

FAULT_RETURN = -10.0
FREE_FLIGHT = 0.03  # [s] of touching nothing after which a ball's flight is ballistic
TUMBLE_TOLERANCE = 0.25  # [rad] around the tip angle that counts as tumbled
REST_SPEED = 0.05  # [m/s] a box slower than this is at rest
GRAVITY = 9.81  # [m/s²]


class WorldEpisodesError(LearnerError):
    """A skill that cannot be learned in its world, or a bad parameter vector."""


@dataclass
class WorldResult:
    """One episode: ``ret`` (what the learner gets), the reward's terms, the outcome."""

    ret: float
    terms: dict
    t_end: float
    done: bool
    fault: str
    ticks: int
    params: dict = field(default_factory=dict)


# -- rewards ------------------------------------------------------------------------------
class _Reward:
    """Common terms: effort, penalized contacts, bound joint limits."""

    def __init__(self, spec: dict, dt: float):
        self.dt = dt
        self.effort_w = spec.get("effort", 0.0)
        self.pairs = tuple(spec.get("contacts", ()))
        self.contact_w = spec.get("contact_penalty", 0.0)
        self.limit_w = spec.get("limit_penalty", 0.0)
        self.effort = self.contact_time = self.limit_time = 0.0

    def common(self, rt, r) -> None:
        self.effort += float(r.u @ r.u) * self.dt
        if self.pairs and rt.sim.contacts is not None:
            pairs = rt.sim.contacts.pairs
            if any(p in pairs for p in self.pairs):
                self.contact_time += self.dt
        if r.limits:
            self.limit_time += self.dt

    def penalties(self) -> float:
        return self.effort_w * self.effort + self.contact_w * self.contact_time + self.limit_w * self.limit_time

    def common_terms(self) -> dict:
        return {"effort": self.effort, "contact_time": self.contact_time, "limit_time": self.limit_time}


class BallDistance(_Reward):
    """``ball_distance``: flight of the ball until it lands (see the module docstring)."""

    def __init__(self, spec: dict, dt: float, scene):
        super().__init__(spec, dt)
        self.name = spec["object"]
        self.weight = spec.get("weight", 1.0)
        d = spec.get("direction")
        self.direction = None if d is None else np.asarray(d, float) / np.linalg.norm(d)
        obj = scene.object(self.name)
        self.radius = obj.size[0] if obj.shape == "sphere" else 0.0
        self.p0 = np.asarray(obj.position, float)
        self.landing = None
        self.free = 0.0
        self.left = False
        grounds = [o.name for o in scene.objects if o.shape == "plane"]
        self._ground_pairs = [tuple(sorted((self.name, g))) for g in grounds]

    def observe(self, rt, r) -> bool:
        """Per tick; True when the episode can stop (the landing point is known)."""
        self.common(rt, r)
        sim = rt.sim
        pairs = sim.contacts.pairs
        p = sim.object_position(self.name)
        if not self.left:
            self.left = float(np.hypot(*(p - self.p0)[:2])) > 1e-3 or p[2] < self.p0[2] - 1e-3
        if not self.left:
            return False
        if any(g in pairs for g in self._ground_pairs):  # it landed
            self.landing = p[:2].copy()
            return True
        if self.name in pairs:
            self.free = 0.0
            return False
        self.free += self.dt
        if self.free >= FREE_FLIGHT:  # ballistic from here: where it will land, z = radius
            v = sim.object_velocity(self.name)[:3]
            h = max(float(p[2]) - self.radius, 0.0)
            t = (v[2] + math.sqrt(v[2] * v[2] + 2 * GRAVITY * h)) / GRAVITY
            self.landing = p[:2] + v[:2] * t
            return True
        return False

    def result(self, rt) -> tuple[float, dict]:
        end = self.landing if self.landing is not None else rt.sim.object_position(self.name)[:2]
        delta = end - self.p0[:2]
        dist = float(delta @ self.direction) if self.direction is not None else float(np.hypot(*delta))
        ret = self.weight * dist - self.penalties()
        return ret, {"distance": dist, "landed": self.landing is not None, **self.common_terms()}


class Tumble(_Reward):
    """``tumble``: the box's tip angle, success when it ends on its next face at rest."""

    def __init__(self, spec: dict, dt: float, scene):
        super().__init__(spec, dt)
        self.name = spec["object"]
        self.angle = spec.get("angle", math.pi / 2)
        a = spec.get("axis")
        self.axis = None if a is None else np.asarray(a, float) / np.linalg.norm(a)
        self.weight = spec.get("weight", 1.0)
        self.bonus = spec.get("success_bonus", 1.0)
        self.time_w = spec.get("time", 0.0)
        self.R0 = None
        self.t_done = None

    def tip(self, rt) -> float:
        """Angle [rad] between the box's initial up axis and its current one (about ``axis`` if given)."""
        _, R = rt.sim.object_pose(self.name)
        if self.R0 is None:
            self.R0 = R
        Rrel = R @ self.R0.T
        if self.axis is None:
            return float(np.arccos(np.clip(Rrel[2, 2], -1.0, 1.0)))
        c = float(np.clip((np.trace(Rrel) - 1) / 2, -1.0, 1.0))
        w = np.array([Rrel[2, 1] - Rrel[1, 2], Rrel[0, 2] - Rrel[2, 0], Rrel[1, 0] - Rrel[0, 1]])
        return float(np.arctan2(0.5 * w @ self.axis, c))

    def observe(self, rt, r) -> bool:
        if self.R0 is None:
            self.tip(rt)
        self.common(rt, r)
        if r.done and self.t_done is None:
            self.t_done = r.t
        return False

    def result(self, rt) -> tuple[float, dict]:
        theta = self.tip(rt)
        v = np.linalg.norm(rt.sim.object_velocity(self.name)[:3])
        success = abs(abs(theta) - self.angle) < TUMBLE_TOLERANCE and v < REST_SPEED
        t = self.t_done if self.t_done is not None else rt.sim.t
        ret = self.weight * min(abs(theta), self.angle) + (self.bonus if success else 0.0) - self.time_w * t - self.penalties()
        return ret, {"tip": theta, "success": bool(success), "speed": float(v), "t_done": t, **self.common_terms()}


class Tour(_Reward):
    """``tour``: pass the points fast and smoothly — minus ``time`` x T, ``jerk`` x ∫|d³q/dt³|² dt
    (third difference of the simulated joint velocity's history) and ``via`` x Σ closest approach²."""

    def __init__(self, spec: dict, dt: float, scene):
        super().__init__(spec, dt)
        self.frame = spec["frame"]
        self.points = np.asarray(spec["points"], float)
        self.time_w, self.jerk_w, self.via_w = spec.get("time", 0.0), spec.get("jerk", 0.0), spec.get("via", 0.0)
        self.closest = np.full(len(self.points), np.inf)
        self.jerk = 0.0
        self.qd1 = self.qd2 = None
        self.t_done = None
        self.path: list = []

    def observe(self, rt, r) -> bool:
        self.common(rt, r)
        # forward kinematics at the record's q: the compiled path never computes the Python model
        # (it read that model's terms as of the last primitive start, where the strokes begin)
        x = rt.model.frame_position(r.q, self.frame)
        d = self.points - x
        np.minimum(self.closest, np.einsum("ij,ij->i", d, d), out=self.closest)
        qd = r.qd
        if self.qd2 is not None:
            j = (qd - 2.0 * self.qd1 + self.qd2) / (self.dt * self.dt)  # [rad/s³]
            self.jerk += float(j @ j) * self.dt
        self.qd2, self.qd1 = self.qd1, qd.copy()
        if r.done and self.t_done is None:
            self.t_done = r.t + self.dt
            return True
        return False

    def result(self, rt) -> tuple[float, dict]:
        T = self.t_done if self.t_done is not None else rt.sim.t
        via = float(self.closest.sum())
        ret = -(self.time_w * T + self.jerk_w * self.jerk + self.via_w * via) - self.penalties()
        return ret, {"time": T, "jerk": self.jerk, "via_sq": via, "via": np.sqrt(self.closest).tolist(),
                     "done": self.t_done is not None, **self.common_terms()}


REWARDS = {"ball_distance": BallDistance, "tumble": Tumble, "tour": Tour}


# -- the rollout ----------------------------------------------------------------------------
class WorldRollout(Rollout):
    """One episode of a skill in its world for a parameter vector (picklable; see the module).

    Parameters
    ----------
    skill : str | os.PathLike | motorik.tasks.Skill
        With a ``learning:`` block and a ``scene:``.
    dt : float
        Tick period [s].
    settle : float
        After the skill is done, keep simulating this long [s] (a tumbling box comes to rest).
    pose : callable(sim, rng) or None
        Randomizes the world after each reset (e.g. the box's pose); gets the rollout's rng.
    """

    error = WorldEpisodesError

    def __init__(self, skill, *, dt: float = 1e-3, settle: float = 0.0, metric: str = "M^-2", pose=None):
        from motorik.tasks import Skill, load_skill

        sk = skill if isinstance(skill, Skill) else load_skill(skill)
        if sk.learning is None:
            raise WorldEpisodesError(f"{sk.file}: learning in the world needs a 'learning:' block (reward, weights, start)")
        self._bind_source(sk)
        self.spec = sk.learning
        self.config = RuntimeConfig(dt=dt, metric=metric, realtime=False)
        self.settle = float(settle)
        self.pose = pose
        self.max_duration = float(self.spec.max_duration)
        self.q0 = None if self.spec.start is None else np.asarray(self.spec.start, float)
        span = self.spec.weight_span
        weights = []
        for p in self.spec.weights:
            th = np.asarray(sk.primitives[p].dmp.theta, float)
            weights.append((p, th, th - span, th + span))
        self._bind_layout(sk, weights, f"{sk.file}: nothing to learn (no learnables, no 'learning: weights')")

    def run(self, theta, rng=None, on_tick=None) -> WorldResult:
        """One episode; ``on_tick(rt, record)`` is called after every tick (plots, studies)."""
        th = self.clip(self.check_theta(theta))
        sk = self.skill(th)
        robot = _robot(self.robot_name)
        reward = REWARDS[self.spec.reward["kind"]](self.spec.reward, self.config.dt, sk.scene)
        rt = WorldRuntime(sk, robot, config=self.config, q0=self.q0, on_record=None)
        if self.pose is not None:
            self.pose(rt.sim, rng if rng is not None else np.random.default_rng(0))
        n_max = int(round(self.max_duration / self.config.dt))
        t_done = None
        k = 0
        r = None
        for k in range(1, n_max + 1):
            r = rt.tick()
            if on_tick is not None:
                on_tick(rt, r)
            if r.fault:
                break
            if reward.observe(rt, r):
                break
            if r.done:
                t_done = r.t if t_done is None else t_done
                if r.t - t_done >= self.settle:
                    break
        if rt.fault:
            ret, terms = FAULT_RETURN, {"fault": rt.fault}
        else:
            ret, terms = reward.result(rt)
        if not math.isfinite(ret):
            ret = FAULT_RETURN
        return WorldResult(float(ret), terms, float(rt.sim.t), bool(r is not None and r.done), rt.fault, k,
                           dict(zip(self.names, th.tolist())))

    def __call__(self, theta, rng=None) -> float:
        return self.run(theta, rng).ret  # the pose randomization draws from rng


class WorldEpisodes(RolloutEpisodes):
    """`motorik.learners.Episodes` over a `WorldRollout`: serial, ``workers`` processes, or Ray.

    ``ray``: None, ``"local"`` or a cluster address (``motorik[distributed]``); the same
    per-rollout seeds give the same returns in all three.
    """

    error = WorldEpisodesError

    def __init__(self, rollout: WorldRollout, *, workers: int = 1, seed: int = 0, ray: str | None = None):
        self.rollout = rollout
        if ray is not None:
            from motorik.learners.ray_episodes import RayEpisodes

            self._inner = RayEpisodes(rollout, returns_only=True, seed=seed, address=ray)
        elif workers > 1:
            self._inner = ProcessPoolEpisodes(rollout, returns_only=True, seed=seed, workers=workers)
        else:
            self._inner = SerialEpisodes(rollout, returns_only=True, seed=seed)



def weights_source(source: str, weights: dict[str, np.ndarray], file: str = "<string>") -> str:
    """The skill source with the inline ``weights:`` rows of the named primitives replaced.

    Each primitive must have an inline DMP whose ``weights`` are written one row per
    dimension (``- [w, w, ...]``), as the shipped skills do; the rows are rewritten in place
    (layout and comments elsewhere kept) with ``repr`` floats, so the numbers round-trip.
    """
    from motorik.tasks import SkillError
    from motorik.tasks.errors import Loc
    from motorik.tasks.yamlsrc import parse_yaml

    root = parse_yaml(source, file)
    lines = source.splitlines(keepends=True)
    prims = root.v.get("primitives") if isinstance(root.v, dict) else None
    for name, theta in weights.items():
        node = prims.v.get(name) if prims is not None else None
        block = None
        if node is not None:
            for kind in ("discrete", "rhythmic"):
                if kind in node.v and isinstance(node.v[kind].v, dict):
                    block = node.v[kind].v.get("weights")
        if block is None or not isinstance(block.v, list) or not all(isinstance(r.v, list) for r in block.v):
            raise SkillError(f"primitive '{name}': no inline 'weights:' written one row per dimension to rewrite",
                             Loc(file, 1, 1))
        rows = block.v
        nb = len(rows[0].v)
        th = np.asarray(theta, float).reshape(len(rows), nb)
        for row, values in zip(rows, th):
            i = row.loc.line - 1
            text = lines[i]
            start = row.loc.col - 1
            end = text.index("]", start) + 1
            if text[start] != "[":
                raise SkillError(f"primitive '{name}': weights rows must be flow lists '[...]'", row.loc)
            lines[i] = text[:start] + "[" + ", ".join(repr(float(v)) for v in values) + "]" + text[end:]
    return "".join(lines)
