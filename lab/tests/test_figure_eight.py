"""The Table 4.1 study, short: one fast cycle (4 s) after a half-cycle ramp, DART plant.

The model-error table runs here on 2 draws at 4 s per cycle and asserts what the full study
(`python -m lab.control --draws 10`, both speeds) states: N = M⁻² comes out best.
"""
import numpy as np
import pytest

from motorik.robots import load_robot
from lab.control.__main__ import main
from lab.control.figure_eight import FigureEight, run_study
from lab.control.model_error import ModelPerturbation
from lab.control.model_error_study import run_model_error_study


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_reference_derivatives_match_finite_differences():
    ref = FigureEight(center=np.array([0.3, 0.0, 0.6]), period=4.0, ramp=4.0)
    x0, v0, a0 = ref.at(0.0)
    assert np.allclose(x0, ref.center) and np.allclose(v0, 0) and np.allclose(a0, 0)  # starts at rest
    h = 1e-5
    for t in (0.7, 2.3, 4.0 + 1e-3, 5.5):  # inside and after the ramp
        xm, vm, _ = ref.at(t - h)
        xp, vp, _ = ref.at(t + h)
        _, v, a = ref.at(t)
        np.testing.assert_allclose((xp - xm) / (2 * h), v, atol=1e-7)
        np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-6)


@pytest.fixture(scope="module")
def short_study(panda):
    return run_study(panda, periods=(4.0,), metrics=("M^-2", "M^-1"),
                     models=(("exact", 1.0), ("inertia +30%", 1.3)), cycles=1, warmup_cycles=0.5, progress=False)


def test_exact_model_tracks_far_better_than_the_real_robot(short_study):
    for metric in ("M^-2", "M^-1"):
        tr = short_study.tracks[("exact", 4.0, metric)]
        assert tr.diverged_at is None and tr.clamped_steps == 0
        # the paper's real arm: 0.013 m; an exact model at 1 kHz leaves only discretization error
        assert tr.rms < 1e-3
        assert tr.max_joint_speed < 5.0  # the null-space PD keeps the redundant joints tame [rad/s]


def test_wrong_inertia_model_shows_in_the_error(short_study):
    for metric in ("M^-2", "M^-1"):
        exact = short_study.rms("exact", 4.0, metric)
        wrong = short_study.rms("inertia +30%", 4.0, metric)
        # +30 % masses over-compensate gravity: a mm-scale offset, far above the exact model's error
        assert wrong > 10 * exact
        assert 1e-3 < wrong < 0.05


def test_table_and_plots(short_study, tmp_path):
    table = short_study.table()
    assert "N=M^-2" in table and "N=M^-1" in table and "paper fast" in table and "0.0130" in table
    assert f"{short_study.rms('exact', 4.0, 'M^-2'):.6f}" in table
    paths = short_study.save_plots(str(tmp_path), "pytest tests/test_figure_eight.py")
    assert len(paths) == 3
    for p in paths:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_cli_runs_a_tiny_study_and_rejects_bad_arguments(capsys):
    code = main(["--periods", "4", "--cycles", "1", "--warmup", "0.25", "--metrics", "M^-2",
                 "--model-error", "1", "--no-plots", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0 and "N=M^-2" in out and "exact fast" in out
    assert main(["--cycles", "0", "--quiet"]) == 2
    assert capsys.readouterr().err.startswith("lab.control: figure-eight: --cycles >= 1")
    assert main(["--draws", "-1", "--quiet"]) == 2
    assert "--draws >= 0" in capsys.readouterr().err


def test_non_uniform_model_errors_put_resolved_acceleration_first(panda, tmp_path):
    """Per-link errors, friction and a payload (2 draws, fast): M^-2 < M^-1 < I in every draw, as in
    the proposal's Table 4.1, and no run leaves the velocity limits."""
    study = run_model_error_study(panda, draws=2, periods=(4.0,), cycles=1, warmup_cycles=0.5, exact=False,
                                  progress=False)
    assert study.m2_best()
    for s in study.seeds:
        r = [study.runs[(s, 4.0, m)]["rms"] for m in ("M^-2", "M^-1", "I")]
        assert r[0] < r[1] < r[2]
        assert 1e-3 < r[0] < 0.05  # [m] a mm-scale error, as on the real arm
    assert max(r["speed_limit_ratio"] for r in study.runs.values()) < 1.0
    table = study.table()
    assert "M^-2 comes out best" in table and "paper fast" in table and "0.0140" in table
    paths = study.save(str(tmp_path), "pytest")
    assert paths[1].endswith(".png") and open(paths[1], "rb").read(4) == b"\x89PNG"


def test_a_model_error_draw_is_reproducible_and_perturbs_every_link(panda):
    m = panda.model
    a, b = ModelPerturbation().draw(m, 7), ModelPerturbation().draw(m, 7)
    np.testing.assert_array_equal(a.mass, b.mass)
    ctrl = a.controller(m)
    masses = np.array([ctrl.pin_model.inertias[i].mass / m.pin_model.inertias[i].mass for i in range(1, 8)])
    np.testing.assert_allclose(masses, a.mass)
    assert np.all(np.abs(masses - 1) <= 0.2) and np.ptp(masses) > 0.05  # non-uniform
    true = a.true_model(m)
    true.compute(m.q_rest, np.zeros(7))
    m.compute(m.q_rest, np.zeros(7))
    assert not np.allclose(true.g, m.g)  # the payload weighs
