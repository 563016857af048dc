"""A learning session: the ask/evaluate/tell loop that saves every update (dmpbbo's
LearningSession, without its kwargs handling).

After every update the directory holds ``session.pkl`` (algorithm, episodes state and
the curve so far; written atomically) and ``learning_curve.csv``; ``learning_curve.png``
is redrawn at the end. Calling :meth:`LearningSession.run` again on the same directory
resumes where the last saved update ended (the Episodes' random streams included, so a
resumed run equals an uninterrupted one).
"""

from __future__ import annotations

import csv
import os
import pickle
import sys
from pathlib import Path

import numpy as np

from .episodes import as_returns
from .errors import LearnerError

__all__ = ["LearningSession", "plot_curve"]


class LearningSession:
    """Run ``algorithm`` on ``episodes``.

    Parameters
    ----------
    algorithm : an object with ``ask()``, ``tell(results)``, ``theta``, ``needs_histories``.
    episodes : an :class:`~.episodes.Episodes`.
    directory : where to save; None keeps everything in memory.
    evaluate : optional callable theta (P,) -> float: a noise-free return of the current
        mean, recorded per update (not counted as rollouts).
    command : text for the figure title (default: this process's command line).
    progress : show a tqdm bar.
    """

    def __init__(self, algorithm, episodes, *, directory=None, evaluate=None, command=None, progress=True):
        if algorithm.needs_histories and episodes.returns_only:
            raise LearnerError(f"{type(algorithm).__name__} needs histories but the Episodes return returns only")
        self.algorithm = algorithm
        self.episodes = episodes
        self.directory = None if directory is None else Path(directory)
        self.evaluate = evaluate
        self.command = command or " ".join([Path(sys.argv[0]).name] + sys.argv[1:])
        self.progress = progress
        self.rows = []  # (update, rollouts, return_mean, return_eval)
        self.rollouts = 0
        if self.directory is not None and (self.directory / "session.pkl").exists():
            self._load()

    # -- persistence
    def _state(self):
        return {"algorithm": self.algorithm, "episodes_state": getattr(self.episodes, "batch_index", None),
                "rows": self.rows, "rollouts": self.rollouts}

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
        with open(self.directory / "session.pkl", "rb") as f:
            st = pickle.load(f)
        self.algorithm = st["algorithm"]
        if st["episodes_state"] is not None:
            self.episodes.batch_index = st["episodes_state"]
        self.rows, self.rollouts = st["rows"], st["rollouts"]

    @property
    def n_updates_done(self):
        return len(self.rows)

    def run(self, n_updates: int):
        """Run until ``n_updates`` updates in total are done (counting resumed ones)."""
        todo = range(self.n_updates_done, int(n_updates))
        if self.progress:
            from tqdm import tqdm

            todo = tqdm(todo, desc=type(self.algorithm).__name__, leave=False)
        for u in todo:
            thetas = self.algorithm.ask()
            results = self.episodes.evaluate(thetas)
            R = as_returns(results)
            self.algorithm.tell(results)
            self.rollouts += len(R)
            ev = float(self.evaluate(self.algorithm.theta)) if self.evaluate else float("nan")
            self.rows.append((u, self.rollouts, float(R.mean()), ev))
            self._save()
        if self.directory is not None:
            plot_curve(self.directory / "learning_curve.png", {"session": np.array(self.rows)}, self.command)
        return self

    def curve(self):
        """(rollouts (U,), return_mean (U,), return_eval (U,))."""
        a = np.array(self.rows, float).reshape(-1, 4)
        return a[:, 1], a[:, 2], a[:, 3]


def plot_curve(path, curves, title, *, xlabel="rollouts", ylabel="return", logy=False):
    """Save a PNG of learning curves. ``curves``: {label: rows (U, 4)} or {label: (x, ys (S, U))}
    (mean and min-max band over seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, c in curves.items():
        if isinstance(c, tuple):
            x, ys = c
            ys = np.atleast_2d(ys)
            m = np.nanmean(ys, 0)
            ax.plot(x, m, label=label)
            if ys.shape[0] > 1:
                ax.fill_between(x, np.nanpercentile(ys, 10, 0), np.nanpercentile(ys, 90, 0), alpha=0.2)
        else:
            c = np.asarray(c)
            y = c[:, 3] if np.all(np.isfinite(c[:, 3])) else c[:, 2]
            ax.plot(c[:, 1], y, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logy:
        ax.set_yscale("log")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
