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
           "DivergenceError"]

