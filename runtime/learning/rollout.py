"""What every episode runner of a skill shares: the skill's source and its parameter vector.

A rollout runs one episode of a skill for a parameter vector ``theta`` (P,): the skill's
``learnable:`` values first (in declaration order), then the DMP weight rows of the chosen
primitives. `SkillRollout` (free space, `motorik learn`) and `WorldRollout` (a skill in its
world) differ only in how an episode runs and is scored; the layout, the bounds, the checks
on ``theta`` and the fresh skill per episode are this one class.
"""
from __future__ import annotations

import os

import numpy as np

from motorik.learners import LearnerError


_PARSED: dict = {}  # (source, file) -> its YAML tree, per process (`_parsed`)
_PARSED_MAX = 8


def _parsed(source: str, file: str):
    """The located YAML tree of a skill's source (tasks.yamlsrc.parse_yaml), parsed once per
    process. Building a skill reads the tree and never changes it (a schema check removes a
    value only from a file with errors, and this source loaded without any when the rollout
    was made), so every episode's skill is built from the same tree."""
    key = (source, file)
    root = _PARSED.get(key)
    if root is None:
        from motorik.tasks.yamlsrc import parse_yaml

        if len(_PARSED) >= _PARSED_MAX:
            _PARSED.clear()
        root = _PARSED[key] = parse_yaml(source, file)
    return root


class Rollout:
    """The parameter layout of one skill and a fresh skill per episode (picklable).

    Subclasses call `_bind_source`, then `_bind_layout` with the weight rows they learn, and
    implement ``run(theta)``; ``rollout(theta, rng=None) -> float`` is the episode's return
    (the signature `SerialEpisodes` and `ProcessPoolEpisodes` expect).
    """

    error: type[LearnerError] = LearnerError  # the error family of the subclass's messages

    def _bind_source(self, sk) -> None:
        """Keep what re-loads the skill in a worker: its source, file, path and base folder."""
        self.source, self.file, self.path = sk.source, sk.file, sk.path
        self.base_dir = os.path.dirname(os.path.abspath(sk.path)) if sk.path else os.getcwd()
        self.skill_name, self.robot_name = sk.name, sk.robot

    def _bind_layout(self, sk, weights, nothing_to_learn: str) -> None:
        """The parameter vector: ``sk``'s learnables, then ``weights`` = [(primitive, init (n,),
        low (n,), high (n,))]; ``nothing_to_learn`` is the error when both are empty."""
        self.param_names = list(sk.parameters)
        bounds = sk.parameter_bounds
        names = list(self.param_names)
        low = [bounds[n][0] for n in names]
        high = [bounds[n][1] for n in names]
        init = [sk.parameters[n] for n in names]
        self.weight_prims: list[tuple[str, int]] = []
        for p, th0, lo, hi in weights:
            th0 = np.asarray(th0, float)
            self.weight_prims.append((p, th0.size))
            names += [f"{p}.theta[{i}]" for i in range(th0.size)]
            low += list(np.broadcast_to(lo, th0.shape))
            high += list(np.broadcast_to(hi, th0.shape))
            init += list(th0)
        if not names:
            raise self.error(nothing_to_learn)
        self.names = names
        self.low, self.high = np.array(low, float), np.array(high, float)
        self.theta0 = np.array(init, float)

    @property
    def n_params(self) -> int:
        """P, the length of a parameter vector."""
        return len(self.names)

    def clip(self, theta) -> np.ndarray:
        """``theta`` (P,) or (B, P) clipped to [low, high] (a new array)."""
        return np.clip(np.asarray(theta, float), self.low, self.high)

    def check_theta(self, theta) -> np.ndarray:
        """``theta`` as a finite (P,) float array, or an error naming the shape and the parameters."""
        th = np.asarray(theta, float)
        if th.shape != (self.n_params,):
            shown = ", ".join(self.names[:8]) + (", ..." if len(self.names) > 8 else "")
            raise self.error(f"theta: expected shape ({self.n_params},) for parameters [{shown}] of skill "
                             f"'{self.skill_name}', got shape {th.shape}")
        if not np.all(np.isfinite(th)):
            raise self.error(f"theta: expected finite values, got {th.tolist()}")
        return th

    def skill(self, theta=None):
        """A fresh `Skill` from the source with ``theta`` (P,) applied after clipping (None: initial values).

        As ``loads_skill(source)`` makes it, from the source's YAML tree parsed once per process
        (`_parsed`): the parse was ~45 ms of a T-ball rollout's ~450; the skill is built anew."""
        from motorik.tasks.errors import Problems
        from motorik.tasks.loader import build_skill
        from motorik.tasks.paths import UNCONFINED

        P = Problems()
        sk = build_skill(_parsed(self.source, self.file), P, file=self.file, base_dir=self.base_dir, source=self.source,
                         path=None, paths=UNCONFINED)
        P.raise_if_errors()
        sk.path = self.path
        if theta is None:
            return sk
        th = self.clip(self.check_theta(theta))
        k = len(self.param_names)
        sk.set_parameters(dict(zip(self.param_names, th[:k].tolist())))
        for p, size in self.weight_prims:
            sk.primitives[p].dmp.theta = th[k: k + size]
            k += size
        return sk

    def run(self, theta):  # pragma: no cover - the subclasses'
        raise NotImplementedError

    def __call__(self, theta, rng=None) -> float:
        return self.run(theta).ret
