"""motorik.learners: policy search over a parameter vector (Ch. 3 of the proposal).

Algorithms see parameter vectors and what episodes returned, through the
:class:`Episodes` protocol -- never a robot or the runtime. One loop shape::

    thetas = algo.ask(); results = episodes.evaluate(thetas); algo.tell(results)

:class:`LearningSession` runs that loop, saving every update (resumable). How to use the
learners on a problem of your own, the policy interface of the action-space learners and
the parameter vector of ``motorik learn``: ``learners/GUIDE.md``; a worked example with a
two-action policy: :mod:`motorik.learners.examples.point_mass`.
"""

from .algorithms import (PIBB, ActionPolicyGradient, DivergenceError, EpisodicPolicyGradient, FiniteDifference, RewardWeightedEM,
                         make_algorithm)
from .bounded import BoundedSearch
from .episodes import Episodes, History, ProcessPoolEpisodes, SerialEpisodes, stack_histories
from .errors import LearnerError
from .policies import GatedMixturePolicy, LinearGaussianPolicy
from .session import LearningSession
from .systems import CartPole, LinearQuadratic, PendulumSwingUp, RandomMDP, SystemEpisodes
from . import estimators

__all__ = [
    "ActionPolicyGradient", "BoundedSearch", "CartPole", "DivergenceError", "Episodes", "EpisodicPolicyGradient", "FiniteDifference",
    "GatedMixturePolicy", "History", "LearnerError", "LearningSession", "LinearGaussianPolicy",
    "LinearQuadratic", "PIBB", "PendulumSwingUp", "ProcessPoolEpisodes", "RandomMDP",
    "RewardWeightedEM", "SerialEpisodes", "SystemEpisodes", "estimators", "make_algorithm", "stack_histories",
]
