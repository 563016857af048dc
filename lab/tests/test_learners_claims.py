"""The proposal's claims as statistical tests, reduced (issue 16).

Each test runs a smaller version of a study (10 fixed seeds, smaller budgets, the learning
rates the full study tuned on seeds 1000-1002 fixed here) and asserts the statement the
full study finds (lab/learners/REPORT.md: 20-30 seeds, full budgets), through the same
claim functions. Every comparison is one-sided at level 0.05 (Mann-Whitney U, or Wilcoxon
signed-rank for runs paired on the same problem and samples). Where the proposal's claim
is refuted, the test asserts the refutation and says so.
"""

import numpy as np
import pytest

from lab.learners import cartpole, gradient_angle, probability_matching, theory_figures
from lab.learners.action_runner import reduced_rows
from lab.learners.claims import LEVEL
from lab.learners.param_runner import run_lockstep
from lab.learners.stats import mann_whitney

SEEDS = list(range(10))


def _dict_rows(rows, columns):
    return [dict(zip(columns, map(str, r))) for r in rows]


# ---------------------------------------------------------------- Fig. 3.5

@pytest.fixture(scope="module")
def angle_rows():
    grid = np.unique(np.round(np.logspace(np.log10(5), np.log10(1200), 16)).astype(int))
    rows = [r for k in ("lqg", "mdp") for s in SEEDS
            for r in gradient_angle.one(k, s, grid, methods=("gpomdp", "enac-x0", "nac-lstdq"))]
    return _dict_rows(rows, gradient_angle.COLUMNS)


def test_fig35_lqg_enac_with_start_state_features_beats_gpomdp_but_not_by_orders_of_magnitude(angle_rows):
    """LQG: eNAC with psi(x0) (3.92) reaches 5 degrees in fewer episodes than GPOMDP
    (reproduced in direction) -- but not 100x fewer: the proposal's "several orders of
    magnitude faster" is REFUTED (full study, 30 seeds: median ratio 7, 95 % CI 4.5-10)."""
    faster, at5, at100 = gradient_angle._ratio_claims(angle_rows, "lqg", "enac-x0", "gpomdp", "Fig. 3.5 (LQG)", "",
                                                      factors=(1.0, 5.0, 100.0), claimed=100.0, target=5.0)
    assert faster.holds and faster.statement.startswith("enac-x0 needs fewer episodes than gpomdp"), faster.line()
    assert at100.holds and at100.verdict == "refuted" and "ratio < 100" in at100.statement, at100.line()


def test_fig35_mdp_enac_is_not_faster_than_gpomdp(angle_rows):
    """On the 3-state MDPs eNAC with one-hot psi(x0) is not even 5x faster than GPOMDP (full
    study: median ratio 0.64): the claim is REFUTED there; NAC-LSTD-Q with the exact critic
    basis beats eNAC on both problems (reproduced)."""
    _, at5, _ = gradient_angle._ratio_claims(angle_rows, "mdp", "enac-x0", "gpomdp", "Fig. 3.5 (MDP)", "",
                                             factors=(1.0, 5.0, 100.0), claimed=100.0)
    assert at5.holds and at5.verdict == "refuted", at5.line()
    for kind in ("lqg", "mdp"):
        (c,) = gradient_angle._ratio_claims(angle_rows, kind, "nac-lstdq", "enac-x0", "", "")
        assert c.holds and c.verdict == "reproduced", c.line()


# ---------------------------------------------------------------- Fig. 3.6

def test_fig36_cartpole_enac_beats_gpomdp_only_with_start_state_features():
    """eNAC with psi(x0) ends with a higher return than GPOMDP (reproduced), but does not beat
    the projection with a quadratic baseline (the proposal's "clearly outperforms both" is
    NOT reproduced: full study -15.1 vs -15.0). 10 seeds, 10 updates of 50 episodes, the
    tuned learning rates (eNAC 8, GPOMDP 4, projection 8); from 0.3 x the LQR gain (return
    about -43) eNAC gets above -20 (the LQR optimum is -14.3)."""
    rows = (reduced_rows("cartpole", "enac-x0", 8.0, SEEDS, 10) + reduced_rows("cartpole", "gpomdp", 4.0, SEEDS, 10)
            + reduced_rows("cartpole", "projection", 8.0, SEEDS, 10))
    from lab.learners.action_runner import final_returns

    start = final_returns([r for r in rows if r["episode"] == "50"], "enac-x0", last=1)
    assert np.all(start < -30), start
    assert np.median(final_returns(rows, "enac-x0")) > -20
    c = cartpole.ordering_claim(rows, "enac-x0", "gpomdp", "Fig. 3.6", "")
    assert c.holds and c.verdict == "reproduced", c.line()
    c = cartpole.ordering_claim(rows, "enac-x0", "projection", "Fig. 3.6", "")
    assert not c.holds and c.verdict == "not reproduced", c.line()


# ---------------------------------------------------------------- Fig. 3.10

def test_fig310_probability_matching_matches_after_nine_iterations():
    """Reproduced: within 0.15 of the optimum after 9 EM iterations of 100 samples on every
    seed, no learning rate; faster than eNAC and REINFORCE with their tuned step (2.0)."""
    rows = [r for m in probability_matching.METHODS for s in SEEDS for r in probability_matching._run(m, s, 2.0)]
    d = _dict_rows(rows, ("method", "seed", "episode", "return"))
    d9 = probability_matching._distance_after(d, "probability-matching", 9)
    assert np.all(d9 < 0.15), d9
    for m in ("enac", "reinforce"):
        assert mann_whitney(d9, probability_matching._distance_after(d, m, 9), "less") < LEVEL


# ---------------------------------------------------------------- Figs. 3.1-3.4

def test_figs31_to_34_in_closed_form():
    """Fig. 3.1: the optimal baseline puts every per-episode term within 90 degrees of the
    true gradient, no baseline half of them. Fig. 3.2: the discounted LQR's optimal gain moves
    with gamma, and the Riccati gain is the numerical optimum. Fig. 3.3: Q is a bowl, A a
    saddle, and A is exactly the compatible approximation with the natural gradient as
    weights. Fig. 3.4: the natural flow reaches the gain and the two-state MDP's optimum in
    fewer steps from every start; on the LQR's *return* the vanilla flow is as fast (it
    shrinks sigma first -- the premature convergence the proposal describes -- which
    raises the return but not the gain): that part of the claim is REFUTED."""
    from scipy.optimize import minimize_scalar

    f = theory_figures.fig31()
    assert theory_figures.within_90(f["optimal"], f["true"], f["prob"]) == 1.0
    assert theory_figures.within_90(f["none"], f["true"], f["prob"]) == 0.5
    for g in (0.3, 0.9, 0.99):
        p = theory_figures.lqr_1d(g)
        res = minimize_scalar(lambda k: -p.expected_return(np.array([k, np.log(1e-3)])),
                              bounds=(-1.9, 0.0), method="bounded", options={"xatol": 1e-10})
        assert res.x == pytest.approx(p.optimal_gain()[0], abs=1e-6)
    k_lo, k_hi = theory_figures.lqr_1d(0.05).optimal_gain()[0], theory_figures.lqr_1d(0.99).optimal_gain()[0]
    assert abs(k_hi - k_lo) > 0.5 * abs(k_hi)
    p = theory_figures.lqr_1d(0.95)
    Q, A = theory_figures.q_and_advantage(p, -0.3, 0.5)
    eq, ea = np.linalg.eigvalsh(theory_figures.hessian_2d(Q)), np.linalg.eigvalsh(theory_figures.hessian_2d(A))
    assert np.all(eq < 0) and ea[0] < 0 < ea[1]
    th = np.array([-0.3, np.log(0.5)])
    w = p.natural_gradient(th)
    rng = np.random.default_rng(0)
    x, u = rng.standard_normal(20), rng.standard_normal(20)
    score = p.policy.grad_log(th, x[:, None], u[:, None])
    np.testing.assert_allclose(A(x, u), score @ w, rtol=1e-8, atol=1e-10)
    flows = theory_figures.flow_table()
    for kind in ("lqr-gain", "mdp"):
        assert all(n < v for _, v, n in flows[kind]), flows[kind]
    assert not any(n < v for _, v, n in flows["lqr-return"]), flows["lqr-return"]


# ---------------------------------------------------------------- Fig. 3.7

def _band():
    from lab.learners import swingup

    r_ref, _ = swingup.reference()
    return (1 + swingup.BAND) * r_ref


def test_fig37_the_proposals_mixture_does_not_swing_up_but_the_energy_features_do():
    """The proposal's mixture of three local linear policies (3.109): eNAC does not swing up
    (full study: 2/20 seeds after 10 000 episodes; here 0/10 after 600) -- the claim that
    eNAC learns the swing-up with this policy is REFUTED. In the energy/PD feature class the
    target is met: CMA-ES on the three gains swings up on >= 9/10 seeds within 500 rollouts
    (one-sided binomial p = 0.011 against a rate of 1/2; full study 20/20, PI^BB 19/20,
    reward-weighted EM 20/20, eNAC 14/20 in action space)."""
    from scipy.stats import binomtest

    thr = _band()
    rows = reduced_rows("swingup-mixture", "enac", 8.0, SEEDS, 12, evaluate=True)
    from lab.learners.action_runner import final_returns

    mix = final_returns(rows, "enac", "return_eval", last=1)
    assert binomtest(int(np.sum(mix >= thr)), 10, 0.5, alternative="less").pvalue < LEVEL, mix
    runs = run_lockstep("swingup-gains", "cma-es", [(8.0, s) for s in SEEDS], 500, checkpoints=2)
    final = np.array([r[-1][1] for r in runs])
    assert binomtest(int(np.sum(final >= thr)), 10, 0.5, alternative="greater").pvalue < LEVEL, final


# ---------------------------------------------------------------- Fig. 3.8 and the outside tasks

def _reach(runs, level):
    out = []
    for r in runs:
        hit = [n for n, R in r if R >= level]
        out.append(hit[0] if hit else 10**6)
    return np.array(out, float)


def test_fig38_enac_shows_no_advantage_over_gpomdp_and_power_beats_both():
    """Fig. 3.8 (1-DOF DMP): eNAC exploring the forcing value per step is NOT faster than
    GPOMDP (the proposal's eNAC advantage is not reproduced: full study -104.1 vs -102.8 after
    2000 episodes, neither reaches 95 % of the way to the optimum) and PoWER exploring the
    weights beats both (reproduced for the probabilistic method). 10 seeds, 500 episodes."""
    from lab.learners.action_runner import final_returns

    rows = reduced_rows("dmp1d", "enac", 2.0, SEEDS, 20, evaluate=True) + \
        reduced_rows("dmp1d", "gpomdp", 8.0, SEEDS, 20, evaluate=True)
    a, b = (final_returns(rows, m, "return_eval", last=1) for m in ("enac", "gpomdp"))
    assert mann_whitney(a, b, "greater") > LEVEL, (a, b)
    power = np.array([r[-1][1] for r in run_lockstep("dmp1d", "power", [(0.25, s) for s in SEEDS], 500,
                                                     checkpoints=2)])
    assert mann_whitney(power, a, "greater") < LEVEL and mann_whitney(power, b, "greater") < LEVEL, (power, a, b)


def test_viapoint_the_fastest_learners_beat_cmaes_but_not_at_200_rollouts():
    """dmpbbo's via-point task, 10 seeds, 400 rollouts, tuned exploration/step: episodic eNAC
    reaches PI^BB's median 400-rollout cost in fewer rollouts than CMA-ES (target: fewer than
    CMA-ES -- met); the other target, <= 200 rollouts, is NOT met (full study: 225, 95 % CI
    above 200)."""
    level = np.median([r[-1][1] for r in run_lockstep("viapoint", "pibb", [(2.0, s) for s in SEEDS], 400,
                                                      checkpoints=4)])
    enac = _reach(run_lockstep("viapoint", "enac-param", [(2.0, s) for s in SEEDS], 400), level)
    cma = _reach(run_lockstep("viapoint", "cma-es", [(0.5, s) for s in SEEDS], 400), level)
    assert mann_whitney(enac, cma, "less") < LEVEL, (enac, cma)
    assert np.median(enac) > 150, enac


def test_power1d_cmaes_is_faster_than_power():
    """Kober's PoWER task: CMA-ES reaches 95 % of the way to the optimum in fewer rollouts than
    PoWER -- the favourable comparison for PoWER is REFUTED on its own task (full study: 90 vs
    238 rollouts). 10 seeds, 400 rollouts."""
    from lab.learners.dmp_tasks import Power1DTask

    r0 = float(Power1DTask()(np.zeros((1, 10)))[0])
    level = r0 + 0.95 * (0.97431 - r0)  # R* by L-BFGS-B (the study computes it)
    power = _reach(run_lockstep("power1d", "power", [(2.0, s) for s in SEEDS], 400), level)
    cma = _reach(run_lockstep("power1d", "cma-es", [(1.0, s) for s in SEEDS], 400), level)
    assert mann_whitney(cma, power, "less") < LEVEL, (cma, power)


def test_point_mass_cmaes_beats_the_gradient_methods():
    """A user's problem (the 2-D point mass, learners/examples): CMA-ES needs fewer rollouts to
    95 % of the way to the optimum than eNAC and GPOMDP in action space (full study: 80 vs
    200 and 260). The gradient methods lose here; the README says so. 10 seeds."""
    meta_r_star = -0.625  # the best stationary gain's return (pointmass.optimum(), L-BFGS-B)
    level = -6.25 + 0.95 * (meta_r_star + 6.25)
    cma = _reach(run_lockstep("pointmass", "cma-es", [(1.0, s) for s in SEEDS], 400), level)
    for m, lr in (("enac", 2.0), ("gpomdp", 4.0)):
        rows = reduced_rows("pointmass", m, lr, SEEDS, 30, evaluate=True, eval_every=1)
        by_seed = {}
        for r in rows:
            by_seed.setdefault(r["seed"], []).append((int(r["episode"]), float(r["return_eval"])))
        grad = _reach([v for _, v in sorted(by_seed.items(), key=lambda kv: int(kv[0]))], level)
        assert mann_whitney(cma, grad, "less") < LEVEL, (m, cma, grad)
