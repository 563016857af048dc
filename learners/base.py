"""The shape every algorithm shares: ``ask()`` -> (B, P), ``tell(results)``, ``theta``.

:class:`Algorithm` records its constructor arguments (:mod:`.config`) so a resumed session
can tell whether it is handed the algorithm it saved. :class:`GradientMethod` adds the
step-size rule and the divergence guard of :mod:`.steps`.
"""
from __future__ import annotations

import numpy as np

from . import steps
from .checks import positive
from .config import Configured
from .errors import LearnerError

__all__ = ["Algorithm", "GradientMethod"]


class Algorithm(Configured):
    """Base of the algorithms: plain picklable objects (their random generator included)."""

    needs_histories = False

    @property
    def name(self) -> str:
        return type(self).__name__

    def _require_asked(self, pending) -> None:
        if pending is None or pending is False:
            raise LearnerError(f"{self.name}.tell() before ask()")


class GradientMethod(Algorithm):
    """Shared by the gradient methods: learning rate, step rule, ``max_step`` and the guard.

    Subclasses call :meth:`_setup_steps` in ``__init__``, and in ``tell``: first
    :meth:`_backtracked` (True: the batch was rejected, nothing else to do), then
    :meth:`_apply` with the gradient.
    """

    def _setup_steps(self, learning_rate, step, max_step, divergence, allowed=steps.STEPS):
        self.learning_rate = positive(learning_rate, "learning_rate", self.name)
        if step not in allowed:
            raise LearnerError(f"{self.name}: step must be one of {allowed}, got {step!r}", field="step",
                               value=step, expected=str(allowed))
        self.step = step
        self.max_step = None if max_step is None else positive(max_step, "max_step", self.name)
        self.guard = steps.DivergenceGuard(divergence)
        # divergence events: dicts with update, test, return_before/after, z, the new learning_rate
        self.events = []

    def _state(self):
        """What a backtrack restores (subclasses with more state override)."""
        return self.theta.copy()

    def _restore(self, state) -> None:
        raise NotImplementedError

    def _backtracked(self, R: np.ndarray) -> bool:
        bad, m0, z, test = self.guard.diverged(R)
        if not bad:
            return False
        self._take_back(m0, float(R.mean()), z, f"the batch mean return fell from {m0:.6g} to {R.mean():.6g} "
                                                f"({z:.3g} standard errors; test: {test})", test)
        return True

    def _overflowed(self, err: LearnerError) -> bool:
        """A batch with non-finite results right after a step (``err`` the refusal): the step
        overflowed the episodes. True if taken back; False if it is not the step's fault
        (no step yet, or the batch already ran the parameters from before the step)."""
        g = self.guard
        if g.mode == "off" or g.reference is None or g.just_backtracked:
            return False
        self._take_back(g.reference[0], float("nan"), float("inf"), f"the episodes returned non-finite results "
                        f"({err})", "non-finite")
        return True

    def _take_back(self, before: float, after: float, z: float, what: str, test: str) -> None:
        g = self.guard
        if g.mode == "raise":
            raise steps.DivergenceError(
                f"{self.name}.tell: {what} after the step of update {g.update} (learning_rate "
                f"{self.learning_rate:g}, step {self.step!r}); lower learning_rate, set max_step, or use "
                "divergence='backtrack'", field="learning_rate", value=self.learning_rate)
        self._restore(g.state_before)
        self.learning_rate *= g.shrink
        g.just_backtracked = True
        self.events.append({"update": g.update, "event": "backtrack", "test": test, "return_before": before,
                            "return_after": after, "z": z, "learning_rate": self.learning_rate})

    def _apply(self, R: np.ndarray, grad: np.ndarray, S=None) -> np.ndarray:
        """The step for ``grad``; records R as the guard's reference. Returns d theta."""
        d = steps.step(grad, self.learning_rate, self.step, S, self.max_step)
        if not np.all(np.isfinite(d)):
            raise steps.DivergenceError(f"{self.name}.tell: update {self.guard.update + 1} produced a non-finite "
                                        f"step {d.tolist()} (gradient {np.asarray(grad).tolist()})", field="theta",
                                        expected="finite")
        self.guard.accept(R, self._state())
        return d
