"""A learner whose mean stays inside a parameter box: projected search over bounded parameters."""
from __future__ import annotations

import numpy as np

from .config import Configured
from .errors import LearnerError

__all__ = ["BoundedSearch"]


class BoundedSearch(Configured):
    """A learner whose mean stays inside the parameter box (projected search).

    Wraps an algorithm with ``ask()``/``tell()``/``theta`` and a ``mean`` attribute
    (`RewardWeightedEM`, `EpisodicPolicyGradient`, `PIBB`, `FiniteDifference`): after
    every ``tell`` the mean is projected onto ``[low, high]``. Without it a mean whose
    optimum lies on a bound drifts past it, and every sample beyond the bound runs the same
    clipped episode: exploration is wasted and the reported mean is not what runs.
    Picklable (a `LearningSession` saves it).

    Parameters
    ----------
    algorithm : object
    low, high : (P,) arrays
    """

    def __init__(self, algorithm, low, high):
        if not hasattr(algorithm, "mean"):
            raise LearnerError(f"BoundedSearch: {type(algorithm).__name__} has no 'mean' to project")
        self.algorithm = algorithm
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)
        P = np.size(algorithm.mean)
        if self.low.shape != (P,) or self.high.shape != (P,) or np.any(self.low > self.high):
            raise LearnerError(f"BoundedSearch: low and high must have shape ({P},) with low <= high, got "
                               f"{self.low.shape} and {self.high.shape}", field="low/high", expected=f"({P},)")
        self.algorithm.mean = np.clip(self.algorithm.mean, self.low, self.high)

    @property
    def needs_histories(self) -> bool:
        return getattr(self.algorithm, "needs_histories", False)

    @property
    def theta(self) -> np.ndarray:
        """The current mean (P,), inside the bounds."""
        return self.algorithm.theta

    def ask(self):
        return self.algorithm.ask()

    def tell(self, results):
        self.algorithm.tell(results)
        self.algorithm.mean = np.clip(self.algorithm.mean, self.low, self.high)
