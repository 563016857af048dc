"""The learners refuse what they cannot learn from, and say so where it enters (issue 16,
findings 1-6): a resumed session with another algorithm, NaN rewards, returns where
histories are needed, exploration that cannot explore, an absolute covariance floor,
multi-action histories for a one-action policy, a diverging step size."""

import numpy as np
import pytest

from motorik.learners import (PIBB, ActionPolicyGradient, DivergenceError, EpisodicPolicyGradient, FiniteDifference,
                              GatedMixturePolicy, History, LearnerError, LearningSession, LinearGaussianPolicy,
                              RewardWeightedEM, SerialEpisodes, SystemEpisodes)
from motorik.learners.examples.point_mass import PointMass2D, deterministic_return, point_mass_policy


def sphere(theta, rng):
    return -float(theta @ theta)


# ---------------------------------------------------------------- 1. resume with another algorithm

def _session(tmp, algo):
    return LearningSession(algo, SerialEpisodes(sphere, returns_only=True, seed=1), directory=tmp,
                           evaluate=lambda th: -float(th @ th), progress=False)


def test_resume_refuses_another_algorithm_and_names_the_difference(tmp_path):
    _session(tmp_path, EpisodicPolicyGradient(np.ones(2), 0.2, n_samples=4, seed=0)).run(2)
    with pytest.raises(LearnerError, match=r"started with a different algorithm.*"
                                           r"EpisodicPolicyGradient \(saved\) vs PIBB \(passed\)") as e:
        _session(tmp_path, PIBB(np.ones(2), 0.04, n_samples=4, seed=0))
    assert e.value.file.endswith("session.pkl") and e.value.field == "algorithm"
    with pytest.raises(LearnerError, match=r"learning_rate: 0\.1 \(saved\) vs 0\.3 \(passed\)"):
        _session(tmp_path, EpisodicPolicyGradient(np.ones(2), 0.2, n_samples=4, learning_rate=0.3, seed=0))
    # the same algorithm resumes (and the session did not change on the refusals)
    s = _session(tmp_path, EpisodicPolicyGradient(np.ones(2), 0.2, n_samples=4, seed=0))
    assert s.n_updates_done == 2
    s.run(3)
    assert s.n_updates_done == 3


def test_session_keeps_the_best_evaluated_parameters():
    """The curve starts with the initial mean; best_evaluated is the best noise-free point
    (it may be the start when learning makes things worse)."""
    algo = EpisodicPolicyGradient(np.zeros(2), 0.5, n_samples=4, learning_rate=0.5, seed=0)
    s = LearningSession(algo, SerialEpisodes(sphere, returns_only=True), evaluate=lambda th: -float(th @ th),
                        progress=False).run(3)  # the optimum is the start: every step leaves it
    assert s.rows[0][:2] == (0, 0) and s.rows[0][3] == 0.0
    assert s.best_evaluated["source"] == "start" and s.best_evaluated["return"] == 0.0
    assert s.best()["return"] == 0.0
    assert all(r[3] < 0 for r in s.rows[1:])


# ---------------------------------------------------------------- 2. NaN rewards, returns instead of histories

def _apg(**kw):
    pol = LinearGaussianPolicy(1)
    return ActionPolicyGradient(pol, np.zeros(2), n_episodes=3, **kw)


def _histories(nan_at=None):
    rng = np.random.default_rng(0)
    hs = []
    for j in range(3):
        r = -rng.random(4)
        if nan_at == j:
            r[2] = np.nan
        hs.append(History(rng.standard_normal((5, 1)), rng.standard_normal((4, 1)), r))
    return hs


@pytest.mark.parametrize("estimator", ["gpomdp", "enac", "projection"])
def test_nan_reward_is_refused_naming_episode_and_step(estimator):
    algo = _apg(estimator=estimator)
    algo.ask()
    with pytest.raises(LearnerError, match=r"episode 1 has a non-finite reward at step 2") as e:
        algo.tell(_histories(nan_at=1))
    assert e.value.field == "histories[1].rewards[2]"
    assert np.all(np.isfinite(algo.theta))


def test_returns_instead_of_histories_is_a_clear_error():
    algo = _apg()
    algo.ask()
    with pytest.raises(LearnerError, match=r"expected a list of 3 History .* got an ndarray of shape \(3,\).*"
                                           r"returns_only is False"):
        algo.tell(np.zeros(3))


def test_nan_return_names_the_episode():
    algo = EpisodicPolicyGradient(np.zeros(2), 0.1, n_samples=4)
    algo.ask()
    with pytest.raises(LearnerError, match=r"return of episode 2 is nan"):
        algo.tell(np.array([0.0, 1.0, np.nan, 2.0]))


# ---------------------------------------------------------------- 3. exploration that cannot explore

@pytest.mark.parametrize("make,match", [
    (lambda: RewardWeightedEM(np.zeros(2), 0.0), r"sigma must be finite and > 0"),
    (lambda: RewardWeightedEM(np.zeros(2), -2.0), r"sigma\[0\] = -2"),
    (lambda: PIBB(np.zeros(2), 0.0, covar_update="decay"), r"covar must be finite and > 0"),
    (lambda: PIBB(np.zeros(2), np.diag([1.0, 0.0])), r"positive definite"),
    (lambda: FiniteDifference(np.zeros(2), 0.0), r"delta must be finite and > 0"),
    (lambda: EpisodicPolicyGradient(np.zeros(2), 0.0), r"sigma must be finite and > 0"),
    (lambda: EpisodicPolicyGradient(np.zeros(2), [0.1, np.nan]), r"sigma\[1\] = nan"),
    (lambda: EpisodicPolicyGradient(np.zeros(2), 0.1, learning_rate=0.0), r"learning_rate must be finite and > 0"),
    (lambda: PIBB(np.zeros(2), 1.0, decay=0.0), r"decay must lie in \(0, 1\]"),
    (lambda: ActionPolicyGradient(LinearGaussianPolicy(1), np.zeros(2), gamma=1.5), r"gamma must lie in \(0, 1\]"),
], ids=["power-0", "power-neg", "pibb-0", "pibb-singular", "fd-0", "epg-0", "epg-nan", "lr-0", "decay-0", "gamma"])
def test_exploration_that_cannot_explore_is_refused_at_construction(make, match):
    with pytest.raises(LearnerError, match=match):
        make()


# ---------------------------------------------------------------- 4. PI^BB's floor is relative

def _pibb_run(scale, covar, n=8):
    """PI^BB on a quadratic whose coordinates are scaled by ``scale``."""
    algo = PIBB(np.zeros(3), covar, n_samples=10, seed=4)
    for _ in range(n):
        th = algo.ask()
        algo.tell(-np.sum((th / scale - [1.0, -2.0, 0.5]) ** 2, 1))
    return algo


def test_pibb_floor_is_relative_so_pibb_is_scale_invariant():
    """Scaling the parameters by c (and the initial covariance by c^2) scales the whole run
    by c: the default floor min_level = 1e-3 is a fraction of the initial covariance. With
    dmpbbo's absolute floor 1.0 a 0.01 covariance would jump to >= 1 at the first update."""
    a = _pibb_run(1.0, 1.0)
    b = _pibb_run(0.1, 0.01)
    np.testing.assert_allclose(b.mean, 0.1 * a.mean, rtol=1e-9)
    np.testing.assert_allclose(b.covar, 0.01 * a.covar, rtol=1e-9)
    first = _pibb_run(0.1, 0.01, n=1)
    assert np.linalg.eigvalsh(first.covar).max() < 0.1  # an absolute floor of 1.0 would put all >= 1
    # the floor: no whitened eigenvalue below min_level after many updates
    small = _pibb_run(0.1, 0.01, n=60)
    assert np.linalg.eigvalsh(small.covar).min() >= 1e-3 * 0.01 * (1 - 1e-9)


# ---------------------------------------------------------------- 5. multi-action policies

def test_one_action_policy_refuses_two_action_histories():
    pol = LinearGaussianPolicy(2)
    with pytest.raises(LearnerError, match=r"actions must have shape \(4, 1\) \(1 per step\), got \(4, 2\)"):
        pol.grad_log(np.zeros(3), np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(LearnerError, match=r"one action per step"):
        GatedMixturePolicy(2, [0.0], 1.0).grad_log(np.zeros(4), np.zeros((4, 2)), np.zeros((4, 2)))


def test_two_action_policy_score_matches_finite_differences():
    pol = LinearGaussianPolicy(3, n_actions=2, sigma_map="exp")
    rng = np.random.default_rng(0)
    th = rng.standard_normal(pol.n_params)
    X = rng.standard_normal((7, 3))
    U = pol.sample_batch(np.tile(th, (7, 1)), X, rng)
    assert U.shape == (7, 2) and pol.n_params == 8

    def logp(t):
        K, s = t[:6].reshape(2, 3), np.exp(t[6:])
        return np.sum(-0.5 * ((U - X @ K.T) / s) ** 2 - np.log(s), axis=1)

    e = 1e-6
    fd = np.array([(logp(th + e * v) - logp(th - e * v)) / (2 * e) for v in np.eye(8)]).T
    np.testing.assert_allclose(pol.grad_log(th, X, U), fd, atol=1e-7)


def test_two_action_point_mass_learns_with_enac():
    """The documented example: eNAC drives the 2-D point mass from K = 0 (return -6.25) to
    better than -1.0 in 40 updates of 20 episodes (seeded; -0.68 when written)."""
    from motorik.learners.examples.point_mass import learn

    theta, curve = learn(40)
    assert curve[0] == pytest.approx(-6.25)
    assert curve[-1] > -1.0, curve[-1]


# ---------------------------------------------------------------- 6. divergence

def _gpomdp_point_mass(divergence, lr=4.0, n=30):
    system, pol = PointMass2D(), point_mass_policy()
    algo = ActionPolicyGradient(pol, np.r_[np.zeros(8), 0.0, 0.0], estimator="gpomdp", n_episodes=10,
                                learning_rate=lr, step="fixed", divergence=divergence)
    ep = SystemEpisodes(system, pol, seed=0)
    for _ in range(n):
        algo.tell(ep.evaluate(algo.ask()))
    return algo, float(deterministic_return(algo.theta[:8], system)[0])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the unguarded run overflows on purpose
def test_fixed_step_gpomdp_diverges_without_the_guard():
    """GPOMDP with step='fixed' and learning rate 4 on the point mass: unguarded, the gains
    run away (return far below the start's -6.25); guarded (the default), every overshoot
    is taken back and the learning rate halved, so the run ends better than it started and
    the events say what happened; divergence='raise' stops at the first overshoot."""
    with pytest.raises(LearnerError, match=r"non-finite"):  # the gains overflow within 3 updates
        _gpomdp_point_mass("off")
    _, J_off = _gpomdp_point_mass("off", n=1)
    assert J_off < -1e100, J_off
    algo, J = _gpomdp_point_mass("backtrack")
    assert J > -6.25, J
    assert algo.events and algo.events[0]["event"] == "backtrack" and algo.learning_rate < 4.0
    assert all(not e["return_after"] >= e["return_before"] for e in algo.events)  # worse, or NaN
    with pytest.raises(DivergenceError, match=r"batch mean return fell from .* standard errors; test: mean\) after the step of "
                                              r"update \d+ \(learning_rate 4"):
        _gpomdp_point_mass("raise")


def test_guard_stays_silent_on_a_well_tuned_run():
    """No false alarms: eNAC with a fixed-KL step on the point mass, 40 updates, no event."""
    system, pol = PointMass2D(), point_mass_policy()
    algo = ActionPolicyGradient(pol, np.r_[np.zeros(8), 0.0, 0.0], n_episodes=20, learning_rate=0.5, step="fisher")
    ep = SystemEpisodes(system, pol, seed=3)
    for _ in range(40):
        algo.tell(ep.evaluate(algo.ask()))
    assert algo.events == [] and algo.learning_rate == 0.5
