"""The studies' machinery on small seeded runs (the full studies run from the command line;
their claims are tests/test_learners_claims.py)."""

import csv

import numpy as np
import pytest

from motorik.learners import ActionPolicyGradient, LearnerError
from lab.learners import STUDY_NAMES, get_study
from lab.learners.__main__ import main
from lab.learners.dmp_tasks import DMP1DTask, ViaPointTask, viapoint_optimum
from lab.learners.forcing_dmp import ForcingNoiseDMP
from lab.learners.lockstep import run_lockstep
from lab.learners.param_runner import run_lockstep as run_param_lockstep
from lab.learners.tuning import grid_around, pick_best
from motorik.primitives import DiscreteDMP


def test_forcing_adapter_actions_are_the_noisy_forcing_values():
    """ForcingNoiseDMP: the actions it reports are forcing values feat . theta + noise, and
    the trajectory it returns is the primitives' rollout with exactly that noise."""
    d = DiscreteDMP(1, 10, tau=1.0, y0=[0.0], g=[1.0])
    f = ForcingNoiseDMP(d, 0.01, 1.0, lambda y, yd, ydd: -yd[:, 1:] ** 2)
    from motorik.learners import LinearGaussianPolicy

    pol = LinearGaussianPolicy(10, sigma_map="exp")
    rng = np.random.default_rng(0)
    th = np.c_[rng.standard_normal((3, 10)), np.full(3, np.log(0.3))]
    X, U, r, _ = f.simulate(pol, th, np.random.default_rng(5))
    eps = U[:, :, 0] - th[:, :10] @ f.feat[1:].T  # the noise the policy drew, samples 1..T-1
    assert np.std(eps) == pytest.approx(0.3, rel=0.1)
    noise = np.c_[np.zeros(3), eps]
    y, yd, ydd = f.trajectories(th[:, :10], noise)
    # the noise was recovered as U - theta . feat, a cancellation: yd carries an absolute error
    # of a few ulps of the actions, so r = -yd^2 is compared on the scale of the largest r
    # (rtol=1e-12 failed on an AVX2-only machine at r = 4.7e-6, off by 5.7e-18)
    np.testing.assert_allclose(r, -yd[:, 1:] ** 2, rtol=0, atol=1e-10 * np.abs(r).max())
    rb = d.rollout_batch(thetas=th[:, :10], dt=0.01, duration=1.0, forcing_noise=noise[..., None])
    np.testing.assert_allclose(y, rb.y[..., 0], atol=1e-12)
    # and the policy's score sees exactly these states and actions
    np.testing.assert_allclose(X[:, :-1], np.broadcast_to(f.feat[1:], X[:, :-1].shape))


def test_viapoint_optimum_is_a_minimum():
    """The closed-form optimum of the convex via-point cost beats random perturbations of it
    and passes within the via-point radius."""
    task = ViaPointTask()
    c, th = viapoint_optimum(task)
    rng = np.random.default_rng(0)
    pert = th + 0.05 * rng.standard_normal((200, 10))
    assert np.all(task.costs(pert) >= c - 1e-12)
    y = task.dmp.rollout_batch(thetas=th[None], dt=task.dt, duration=task.duration).y[0, task.i_via, 0]
    assert abs(y - 3.0) <= 0.1 + 1e-6
    assert c < task.costs(np.zeros((1, 10)))[0]


def test_viapoint_learning_happens():
    """Issue 10: learning, not just a CSV header. PI^BB (dmpbbo's settings) and PoWER on 5
    fixed seeds with 150 rollouts each: every seed's final cost is below 0.7 x the start
    cost 0.65 and the median below a quarter of it (0.11 for PI^BB when written), and no
    seed beats the exact optimum."""
    task = ViaPointTask()
    c0, c_star = task.costs(np.zeros((1, 10)))[0], viapoint_optimum(task)[0]
    for method in ("pibb", "power"):
        runs = run_param_lockstep("viapoint", method, [(1.0, s) for s in range(5)], 150)
        final = np.array([-r[-1][1] for r in runs])
        assert np.all(final < 0.7 * c0) and np.median(final) < 0.25 * c0, (method, final, c0)
        assert np.all(final >= c_star - 1e-9)
        assert all(r[0][0] == 0 and r[-1][0] >= 150 for r in runs)


def test_dmp1d_learning_happens_in_action_space():
    """Issue 10: eNAC exploring the forcing value per step (Fig. 3.8) lowers the 1-DOF
    task's cost on every one of 5 seeds within 12 updates of 25 episodes: the noise-free
    return rises from -146 by more than 25 (to about -108 when written)."""
    task = DMP1DTask()
    from motorik.learners import LinearGaussianPolicy

    pol = LinearGaussianPolicy(10, sigma_map="exp")
    algos = [ActionPolicyGradient(pol, np.r_[np.zeros(10), np.log(0.5)], n_episodes=25, learning_rate=2.0,
                                  step="fisher") for _ in range(5)]
    out = run_lockstep(task.sim, pol, algos, 12, stream=0, evaluate=lambda th: task(th[:, :10]), eval_every=12)
    start, end = np.array([o[0][2] for o in out]), np.array([o[-1][2] for o in out])
    assert np.all(start == pytest.approx(-146.1, abs=0.1))
    assert np.all(end > start + 25), (start, end)


def test_tuning_grid_and_pick():
    assert grid_around(1.0) == (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
    assert grid_around(2.0, 5) == (0.5, 1.0, 2.0, 4.0, 8.0)
    rows = [("a", v, s, -abs(np.log2(v) - 1) + 0.01 * s) for v in grid_around(1.0) for s in range(3)]
    rows.append(("a", 4.0, 9, float("nan")))  # a diverged tuning run counts as the worst
    assert pick_best(rows, {"a": grid_around(1.0)}) == {"a": 2.0}


def test_cli_writes_csv_png_summary_and_the_report(tmp_path):
    name = "probability-matching"
    main([name, "--seeds", "3", "--out", str(tmp_path), "--workers", "1", "--quick"])
    with open(tmp_path / f"{name}.csv") as f:
        assert list(next(csv.reader(f))) == ["method", "seed", "episode", "return"]
    assert (tmp_path / f"{name}_tuning.csv").exists() and (tmp_path / f"{name}_meta.json").exists()
    assert (tmp_path / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / f"{name}_summary.txt").read_text().startswith(f"# {name}")
    main(["report", "--out", str(tmp_path), "--report", str(tmp_path / "REPORT.md")])
    text = (tmp_path / "REPORT.md").read_text()
    assert "## All claims" in text and "**reproduced**" in text


def test_unknown_study_is_an_error():
    with pytest.raises(LearnerError, match="unknown study"):
        get_study("cartpol")
    assert "cartpole" in STUDY_NAMES
