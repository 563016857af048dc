"""A learning session: the ask/evaluate/tell loop that saves every update (dmpbbo's
LearningSession, without its kwargs handling).

After every update the directory holds ``session.pkl`` (algorithm, episodes state, the
curve so far and the best evaluated parameters; written atomically) and
``learning_curve.csv``; ``learning_curve.png`` (the start included) is redrawn at the end.
Calling :meth:`LearningSession.run` again on the same directory with the same algorithm
resumes where the last saved update ended (the Episodes' random streams included, so a
resumed run equals an uninterrupted one); a different algorithm is refused.
"""

from __future__ import annotations

import csv
import os
import pickle
import sys
from pathlib import Path

import numpy as np

from .config import describe, differences
from .episodes import as_returns
from .errors import LearnerError

__all__ = ["LearningSession", "plot_curve"]


class LearningSession:
    """Run ``algorithm`` on ``episodes``.

    Parameters
    ----------
    algorithm : an object with ``ask()``, ``tell(results)``, ``theta``, ``needs_histories``.
    episodes : an :class:`~.episodes.Episodes`.
    directory : where to save; None keeps everything in memory. If it holds a saved
        session, that session resumes -- but only with the same algorithm: the class and
        constructor arguments (``algorithm.config``) of the one passed must equal the saved
        one's, else a `LearnerError` lists the differences (it never silently continues
        another algorithm).
    evaluate : optional callable theta (P,) -> float: a noise-free return of the current
        mean, recorded for the start and after every update (not counted as rollouts).
    command : text for the figure title (default: this process's command line).
    progress : show a tqdm bar.
    start_return : the start's return when it is known and ``evaluate`` is None (e.g. a
        deterministic episode the caller already ran): recorded as update 0 and as the
        start in :attr:`best_evaluated`.

    Attributes
    ----------
    rows : list of (update, rollouts, return_mean, return_eval); update 0 is the start
        (before any update, rollouts 0, return_mean NaN) when ``evaluate`` is given.
    best_evaluated : dict or None
        The best noise-free evaluation so far: ``{"theta", "return", "source"}`` with
        source ``"start"`` or ``"mean after update k"``.
    best_rollout : dict or None
        The best single rollout so far (parameter-space algorithms only: their rollouts
        run different parameters), source ``"rollout i of update k"``. For stochastic
        episodes its return is an optimistic estimate.
    """

    def __init__(self, algorithm, episodes, *, directory=None, evaluate=None, command=None, progress=True,
                 start_return=None):
        if algorithm.needs_histories and episodes.returns_only:
            raise LearnerError(f"{type(algorithm).__name__} needs histories but the Episodes return returns only")
        self.algorithm = algorithm
        self.episodes = episodes
        self.directory = None if directory is None else Path(directory)
        self.evaluate = evaluate
        self.command = command or " ".join([Path(sys.argv[0]).name] + sys.argv[1:])
        self.progress = progress
        self.start_return = None if start_return is None else float(start_return)
        self.rows = []
        self.rollouts = 0
        self.best_evaluated = None
        self.best_rollout = None
        if self.directory is not None and (self.directory / "session.pkl").exists():
            self._load()

    # -- persistence
    def _state(self):
        return {"algorithm": self.algorithm, "episodes_state": getattr(self.episodes, "batch_index", None),
                "rows": self.rows, "rollouts": self.rollouts, "best_evaluated": self.best_evaluated,
                "best_rollout": self.best_rollout}

    def _save(self):
        if self.directory is None:
            return
        self.directory.mkdir(parents=True, exist_ok=True)
        tmp = self.directory / "session.pkl.tmp"
        with open(tmp, "wb") as f:
            pickle.dump(self._state(), f)
        os.replace(tmp, self.directory / "session.pkl")
        with open(self.directory / "learning_curve.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["update", "rollouts", "return_mean", "return_eval"])
            w.writerows(self.rows)

    def _load(self):
        path = self.directory / "session.pkl"
        with open(path, "rb") as f:
            st = pickle.load(f)
        saved, new = describe(st["algorithm"]), describe(self.algorithm)
        if saved != new:
            diff = differences(saved, new)
            raise LearnerError(
                f"{path}: this session was started with a different algorithm; resuming would continue the saved "
                f"one, not the one passed ({'; '.join(diff)}). Pass the same algorithm to resume, or use a new "
                f"directory to start over", file=str(path), field="algorithm", expected=_short(saved),
                value=_short(new))
        self.algorithm = st["algorithm"]
        if st["episodes_state"] is not None:
            self.episodes.batch_index = st["episodes_state"]
        self.rows, self.rollouts = st["rows"], st["rollouts"]
        self.best_evaluated, self.best_rollout = st.get("best_evaluated"), st.get("best_rollout")

    @property
    def n_updates_done(self):
        return sum(1 for r in self.rows if r[0] > 0)

    def _record_eval(self, update: int) -> float:
        theta = np.array(self.algorithm.theta, float)
        if self.evaluate:
            ev = float(self.evaluate(theta))
        elif update == 0 and self.start_return is not None:
            ev = self.start_return
        else:
            return float("nan")
        if np.isfinite(ev) and (self.best_evaluated is None or ev > self.best_evaluated["return"]):
            self.best_evaluated = {"theta": theta, "return": ev,
                                   "source": "start" if update == 0 else f"mean after update {update}"}
        return ev

    def _record_rollouts(self, thetas, R, update: int) -> None:
        if self.algorithm.needs_histories:
            return  # every rollout ran the same parameters; only the action noise differed
        i = int(np.argmax(R))
        if self.best_rollout is None or R[i] > self.best_rollout["return"]:
            self.best_rollout = {"theta": np.array(thetas[i], float), "return": float(R[i]),
                                 "source": f"rollout {i} of update {update}"}

    def best(self) -> dict:
        """The best evaluated parameters: the better of :attr:`best_evaluated` and
        :attr:`best_rollout` (``{"theta", "return", "source"}``)."""
        cands = [b for b in (self.best_evaluated, self.best_rollout) if b is not None]
        if not cands:
            raise LearnerError("LearningSession.best: nothing evaluated yet (no evaluate callable and no rollouts)")
        return max(cands, key=lambda b: b["return"])

    def run(self, n_updates: int):
        """Run until ``n_updates`` updates in total are done (counting resumed ones)."""
        if not self.rows and (self.evaluate or self.start_return is not None):
            self.rows.append((0, 0, float("nan"), self._record_eval(0)))
        todo = range(self.n_updates_done + 1, int(n_updates) + 1)
        if self.progress:
            from tqdm import tqdm

            todo = tqdm(todo, desc=type(self.algorithm).__name__, leave=False)
        for u in todo:
            thetas = self.algorithm.ask()
            results = self.episodes.evaluate(thetas)
            R = as_returns(results)
            self.algorithm.tell(results)
            self.rollouts += len(R)
            self._record_rollouts(thetas, R, u)
            self.rows.append((u, self.rollouts, float(R.mean()), self._record_eval(u)))
            self._save()
        if self.directory is not None:
            plot_curve(self.directory / "learning_curve.png", {"session": np.array(self.rows)}, self.command)
        return self

    def curve(self):
        """(rollouts (U,), return_mean (U,), return_eval (U,)); the start first when evaluated."""
        a = np.array(self.rows, float).reshape(-1, 4)
        return a[:, 1], a[:, 2], a[:, 3]


def _short(d) -> str:
    return d[0] if isinstance(d, tuple) and d and isinstance(d[0], str) else repr(d)


def plot_curve(path, curves, title, *, xlabel="rollouts", ylabel="return", logy=False, ref=None, ref_label=None):
    """Save a PNG of learning curves. ``curves``: {label: rows (U, 4)} (a session's rows) or
    {label: (x, ys (S, U))} (median and p10-p90 band over S seeds); ``ref``: a horizontal
    reference line (e.g. the optimum)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, c in curves.items():
        if isinstance(c, tuple):
            x, ys = c[0], np.atleast_2d(c[1])
            ax.plot(x, np.nanmedian(ys, 0), label=label)
            if ys.shape[0] > 1:
                ax.fill_between(x, np.nanpercentile(ys, 10, 0), np.nanpercentile(ys, 90, 0), alpha=0.2)
        else:
            c = np.asarray(c)
            evals = np.isfinite(c[:, 3])
            if evals.any():  # noise-free returns, the start (rollouts 0) included
                ax.plot(c[evals, 1], c[evals, 3], "o-", ms=3, label=f"{label}: noise-free mean")
            batch = np.isfinite(c[:, 2])
            ax.plot(c[batch, 1], c[batch, 2], ".", alpha=0.6, label=f"{label}: batch mean")
    if ref is not None:
        ax.axhline(ref, color="k", lw=0.8, ls="--", label=ref_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logy:
        ax.set_yscale("log")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
