"""The ``Episodes`` protocol: what an algorithm may ask of the world.

An algorithm never sees a robot, a simulator or the runtime. It hands a batch of
parameter vectors to an object that satisfies :class:`Episodes` and gets back either
one return per vector or one :class:`History` per vector (states, actions and rewards
per step) when it needs the action-space likelihood ratio.

Implementations here:

* :class:`SerialEpisodes` -- runs ``rollout(theta, rng)`` in this process.
* :class:`ProcessPoolEpisodes` -- the same with ``concurrent.futures`` workers.

Both draw one independent random stream per rollout from
``SeedSequence([seed, batch_index, i])``, so a batch gives identical results whatever
the number of workers, and a resumed session continues the same streams.

Design note: a distributed engine (Ray) slots in without touching any algorithm.
``RayEpisodes.evaluate`` would ship ``rollout`` once (``ray.remote(rollout)``), submit
``remote.remote(theta_i, seed_i)`` for the same per-rollout seeds and ``ray.get`` the
list in submission order; algorithms only call ``evaluate`` and read ``returns_only``.
"""

from __future__ import annotations

import concurrent.futures as cf
from dataclasses import dataclass
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from .errors import LearnerError

__all__ = [
    "History",
    "Episodes",
    "SerialEpisodes",
    "ProcessPoolEpisodes",
    "stack_histories",
    "as_returns",
]


@dataclass
class History:
    """One episode.

    Attributes
    ----------
    states : ndarray (T + 1, n)
        States x_0 .. x_T.
    actions : ndarray (T, m)
        Actions u_0 .. u_{T-1}.
    rewards : ndarray (T,)
        r_{k+1} received after action k (Def. 1, 3.8).
    active : ndarray (T,) of bool, optional
        False after the episode terminated early: no action was taken at that step
        (its likelihood-ratio term is zero) but the reward still counts, so a fall can
        be charged for the remaining time. Default all True.
    """

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    active: np.ndarray | None = None

    def __post_init__(self):
        self.states = np.atleast_2d(np.asarray(self.states, float))
        self.actions = np.asarray(self.actions, float)
        if self.actions.ndim == 1:
            self.actions = self.actions[:, None]
        self.rewards = np.asarray(self.rewards, float).reshape(-1)
        T = self.rewards.shape[0]
        if self.actions.shape[0] != T or self.states.shape[0] != T + 1:
            raise LearnerError(
                f"History: expected states (T+1, n), actions (T, m), rewards (T,); got "
                f"states {self.states.shape}, actions {self.actions.shape}, rewards {self.rewards.shape}"
            )
        if self.active is None:
            self.active = np.ones(T, bool)
        else:
            self.active = np.asarray(self.active, bool).reshape(-1)

    @property
    def ret(self) -> float:
        """Undiscounted return sum_k r_k."""
        return float(self.rewards.sum())


@runtime_checkable
class Episodes(Protocol):
    """Run a batch of parameter vectors.

    ``evaluate(thetas)`` takes ``thetas`` (B, P) and returns an ndarray (B,) of
    returns when ``returns_only`` is True, else a list of B :class:`History`.
    """

    returns_only: bool

    def evaluate(self, thetas: np.ndarray): ...


def as_returns(results) -> np.ndarray:
    """Returns (B,) from either an array of returns or a list of histories."""
    if isinstance(results, np.ndarray):
        return results.astype(float).reshape(-1)
    if len(results) and isinstance(results[0], History):
        return np.array([h.ret for h in results])
    return np.asarray(results, float).reshape(-1)


def stack_histories(histories):
    """Stack equal-length histories.

    Returns
    -------
    X : (M, T + 1, n), U : (M, T, m), r : (M, T), active : (M, T) bool
    """
    if not histories or not isinstance(histories[0], History):
        raise LearnerError("expected a non-empty list of History (did the Episodes return returns only?)")
    T = histories[0].rewards.shape[0]
    if any(h.rewards.shape[0] != T for h in histories):
        raise LearnerError("histories must have the same length T (pad with active=False)")
    X = np.stack([h.states for h in histories])
    U = np.stack([h.actions for h in histories])
    r = np.stack([h.rewards for h in histories])
    a = np.stack([h.active for h in histories])
    return X, U, r, a


def _check_thetas(thetas) -> np.ndarray:
    thetas = np.asarray(thetas, float)
    if thetas.ndim != 2:
        raise LearnerError(f"Episodes.evaluate: thetas must be (B, P), got shape {thetas.shape}")
    return thetas


def _run_chunk(rollout, thetas, seeds):
    return [rollout(th, np.random.default_rng(s)) for th, s in zip(thetas, seeds)]


class SerialEpisodes:
    """Run ``rollout(theta (P,), rng) -> float | History`` for each row, in this process.

    Parameters
    ----------
    rollout : callable
        One episode. Must return a float (``returns_only=True``) or a History.
    returns_only : bool
        What ``rollout`` returns.
    seed : int
        Root of the per-rollout random streams.
    """

    def __init__(self, rollout: Callable, *, returns_only: bool, seed: int = 0):
        self.rollout = rollout
        self.returns_only = bool(returns_only)
        self.seed = int(seed)
        self.batch_index = 0  # part of the session state: a resumed run continues the streams

    def _seeds(self, B):
        root = np.random.SeedSequence([self.seed, self.batch_index])
        self.batch_index += 1
        return root.spawn(B)

    def _pack(self, out):
        if self.returns_only:
            arr = np.asarray(out, float)
            if arr.ndim != 1:
                raise LearnerError("rollout must return one float per theta when returns_only=True")
            return arr
        if not all(isinstance(h, History) for h in out):
            raise LearnerError("rollout must return a History when returns_only=False")
        return out

    def evaluate(self, thetas):
        thetas = _check_thetas(thetas)
        return self._pack(_run_chunk(self.rollout, thetas, self._seeds(len(thetas))))


class ProcessPoolEpisodes(SerialEpisodes):
    """:class:`SerialEpisodes` run by ``workers`` processes (``concurrent.futures``).

    ``rollout`` must be picklable (a module-level function or a picklable object).
    Results are identical to :class:`SerialEpisodes` with the same seed. Use as a context
    manager or call :meth:`close`.
    """

    def __init__(self, rollout: Callable, *, returns_only: bool, seed: int = 0, workers: int = 2):
        super().__init__(rollout, returns_only=returns_only, seed=seed)
        if workers < 1:
            raise LearnerError(f"ProcessPoolEpisodes: workers must be >= 1, got {workers}")
        self.workers = int(workers)
        self._pool = cf.ProcessPoolExecutor(max_workers=self.workers)

    def evaluate(self, thetas):
        thetas = _check_thetas(thetas)
        seeds = self._seeds(len(thetas))
        # contiguous chunks, one per worker: fewer pickles than one task per rollout
        idx = np.array_split(np.arange(len(thetas)), self.workers)
        futs = [self._pool.submit(_run_chunk, self.rollout, thetas[i], [seeds[j] for j in i]) for i in idx if len(i)]
        out = [x for f in futs for x in f.result()]
        return self._pack(out)

    def close(self):
        self._pool.shutdown(wait=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __getstate__(self):
        d = self.__dict__.copy()
        d.pop("_pool", None)
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)
        self._pool = cf.ProcessPoolExecutor(max_workers=self.workers)
