"""Step-size rules of the gradient methods, and their divergence guard.

Rules (``step=``):

* ``"normalized"``: ``theta += alpha g / |g|`` -- one learning rate works across problems of
  any return scale;
* ``"fisher"``: ``theta += alpha g / sqrt(g^T F g)``, a step of fixed length in the Fisher
  metric, with F estimated from the episode scores S (M, P) as ``<S S^T>``, i.e.
  ``KL(pi_old || pi_new) ~ alpha^2 / 2`` -- invariant to how theta is scaled, the natural
  choice for natural gradients (Sec. 3.3);
* ``"fixed"``: ``theta += alpha g`` (the plain rule of 3.17).

``max_step`` caps ``|d theta|`` (a trust region in the parameters' own units).

The guard (``divergence=``): a gradient method runs each batch at the parameters its last
step produced. If that batch's mean return is worse than the batch before the step by more
than ``z`` standard errors of the difference (``z = 4``: a false alarm once in ~30 000
updates when nothing changed), or a rank test puts nearly all of it below the batch before
(an overshoot also inflates the spread the first test divides by), or its episodes overflowed (non-finite results right after
a step), the step overshot: ``"backtrack"`` (default) returns to
the parameters before it and halves the learning rate, recording an event in
``algo.events``; ``"raise"`` raises :class:`DivergenceError`; ``"off"`` does nothing. A
step to a non-finite parameter vector is always an error.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import LearnerError

__all__ = ["STEPS", "DIVERGENCE", "DivergenceError", "step", "DivergenceGuard"]

STEPS = ("normalized", "fixed", "fisher")
DIVERGENCE = ("backtrack", "raise", "off")


class DivergenceError(LearnerError):
    """A gradient step made the return significantly worse (``divergence="raise"``), or a
    step produced a non-finite parameter vector."""


def step(grad, alpha: float, rule: str, S=None, max_step=None) -> np.ndarray:
    """The parameter change for gradient ``grad`` (P,) under ``rule`` (see the module
    docstring); ``S`` (M, P) episode scores for ``"fisher"``."""
    if rule == "fixed":
        d = alpha * grad
    elif rule == "fisher":
        q = float(np.mean((S @ grad) ** 2))
        d = alpha * grad / math.sqrt(q) if q > 0 else np.zeros_like(grad)
    else:
        n = float(np.linalg.norm(grad))
        d = alpha * grad / n if n > 0 else np.zeros_like(grad)
    if max_step is not None:
        n = float(np.linalg.norm(d))
        if n > max_step:
            d = d * (max_step / n)
    return d


class DivergenceGuard:
    """Compares each batch with the one before the last step (see the module docstring).

    Parameters
    ----------
    mode : {"backtrack", "raise", "off"}
    z : float
        Threshold in standard errors of the difference of the two batch means.
    shrink : float
        Factor on the learning rate per backtrack.
    """

    def __init__(self, mode: str = "backtrack", z: float = 4.0, shrink: float = 0.5, p_rank: float = 1e-4):
        if mode not in DIVERGENCE:
            raise LearnerError(f"divergence must be one of {DIVERGENCE}, got {mode!r}", field="divergence",
                               value=mode, expected=str(DIVERGENCE))
        self.mode, self.z, self.shrink, self.p_rank = mode, float(z), float(shrink), float(p_rank)
        self.reference = None  # (mean, var, n, returns) of the batch before the last step
        self.state_before = None  # the algorithm's state (parameters) before the last step
        self.update = 0
        self.just_backtracked = False  # the next batch runs state_before again

    def diverged(self, R: np.ndarray) -> tuple[bool, float, float, str]:
        """(diverged?, reference mean, z-score, which test) of a batch of returns R run after the last step.

        Two tests, either suffices: the difference of the batch means exceeds ``z`` standard
        errors (Welch), or -- because an overshoot inflates the new batch's own spread until
        the mean test cannot see it -- the one-sided Mann-Whitney test puts the new batch
        below the reference at p < ``p_rank`` (1e-4: nearly every new return below nearly
        every old one; needs batches of >= 8).
        """
        if self.mode == "off" or self.reference is None:
            return False, float("nan"), 0.0, ""
        m0, v0, n0 = self.reference[:3]
        m = float(R.mean())
        v = float(R.var(ddof=1)) if len(R) > 1 else 0.0
        se = math.sqrt(v0 / n0 + v / len(R))
        drop = m0 - m
        if se == 0.0:  # deterministic returns: any real decrease is one
            return drop > 1e-12 * max(1.0, abs(m0)), m0, math.inf if drop > 0 else 0.0, "deterministic"
        z = drop / se
        if z > self.z:
            return True, m0, z, "mean"
        if drop > 0 and min(n0, len(R)) >= 8:
            from scipy.stats import mannwhitneyu

            p = mannwhitneyu(R, self.reference[3], alternative="less").pvalue
            if p < self.p_rank:
                return True, m0, z, f"rank (p = {p:.1e})"
        return False, m0, z, ""

    def accept(self, R: np.ndarray, state_before) -> None:
        """Record the batch R (run at the algorithm's ``state_before``, a copy it owns) as
        the reference of the next step."""
        v = float(R.var(ddof=1)) if len(R) > 1 else 0.0
        self.reference = (float(R.mean()), v, len(R), np.array(R, float))
        self.state_before = state_before
        self.just_backtracked = False
        self.update += 1

