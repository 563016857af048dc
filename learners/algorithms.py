"""The policy-search algorithms, all with one loop shape::

    thetas = algo.ask()            # (B, P) parameter vectors to run
    results = episodes.evaluate(thetas)
    algo.tell(results)             # returns (B,) or histories, see ``needs_histories``

``algo.theta`` is the current (mean) parameter vector. Algorithms are plain picklable
objects (their random generator included), so a session can save and resume them; each
records its constructor arguments (``algo.config``) so a resumed session can check it was
handed the same algorithm.

Parameter-space exploration (episodic; DMP weights, transition phases), :mod:`.episodic`
and :mod:`.em`: :class:`EpisodicPolicyGradient` (REINFORCE with optimal baselines, or
eNAC, on ``theta ~ N(mean, diag sigma^2)``), :class:`FiniteDifference` (3.19),
:class:`RewardWeightedEM` (probability matching / reward-weighted regression, 3.4; with
``n_best`` it is PoWER), :class:`PIBB` (dmpbbo's PI^BB, the via-point peer).

Action-space exploration (``N(u | K x, diag sigma^2)``, the gated mixture 3.109),
:mod:`.action_space`: :class:`ActionPolicyGradient` with estimator ``reinforce``,
``gpomdp``, ``projection``, ``enac`` or ``lstdq`` (NAC with LSTD-Q(lambda)).

The gradient methods share the step-size rules and the divergence guard of
:mod:`.steps`; the EM methods have no learning rate. Bad input is refused where it
enters (:mod:`.checks`): zero or negative exploration at construction, NaN returns and
returns-instead-of-histories in ``tell``, each a `LearnerError` naming the argument or
episode.
"""

from .action_space import ActionPolicyGradient
from .em import PIBB, RewardWeightedEM
from .episodic import EpisodicPolicyGradient, FiniteDifference
from .steps import DivergenceError

__all__ = ["EpisodicPolicyGradient", "FiniteDifference", "RewardWeightedEM", "PIBB", "ActionPolicyGradient",
           "DivergenceError", "make_algorithm", "MIN_SAMPLES", "NAMES"]



# --- one registry of the episodic learners the CLI and the lab's drivers run by name ---
# the fewest samples per batch each needs: eNAC regresses (two at least), PI^BB weights a
# batch (one sample is no batch); PoWER keeps the best of any batch
MIN_SAMPLES = {"power": 1, "enac": 2, "pibb": 2}
NAMES = tuple(MIN_SAMPLES)


def make_algorithm(name: str, theta0, sigma, *, n_samples: int, seed: int, learning_rate: float = 0.5):
    """The named episodic learner over parameters ``theta0`` (P,) with exploration ``sigma`` (P,).

    ``power``: reward-weighted EM keeping the ``n_samples`` best (PoWER, 3.4) with adapted
    exploration; ``enac``: the episodic Natural Actor-Critic with a Fisher-scaled step of
    ``learning_rate``; ``pibb``: PI^BB with a decaying covariance. ``n_samples`` below
    ``MIN_SAMPLES[name]`` or an unknown name is a `LearnerError` naming the argument.
    """
    import numpy as np

    from .errors import LearnerError

    if name not in MIN_SAMPLES:
        raise LearnerError(f"algorithm {name!r}: expected one of {', '.join(NAMES)}", field="algo")
    if int(n_samples) < MIN_SAMPLES[name]:
        raise LearnerError(f"{name} needs at least {MIN_SAMPLES[name]} rollouts per update, got {n_samples}",
                           field="n_samples")
    sigma = np.asarray(sigma, dtype=float)
    if name == "power":
        return RewardWeightedEM(theta0, sigma, n_samples=n_samples, n_best=n_samples, weighting="exp",
                                adapt_sigma=True, n_best_sigma=n_samples, seed=seed)
    if name == "enac":
        return EpisodicPolicyGradient(theta0, sigma, estimator="enac", n_samples=n_samples,
                                      learning_rate=learning_rate, step="fisher", seed=seed)
    return PIBB(theta0, np.diag(sigma**2), n_samples=n_samples, eliteness=10.0, covar_update="decay", decay=0.9,
                seed=seed)
