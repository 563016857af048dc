"""Small seeded versions of the studies (the full ones run from the command line)."""

import csv

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP
from motorik.learners.studies import STUDY_NAMES, get_study
from motorik.learners.studies.__main__ import main
from motorik.learners.studies.dmp_tasks import ViaPointTask, viapoint_optimum
from motorik.learners.studies.forcing_dmp import ForcingNoiseDMP
from motorik.learners import LearnerError


def test_forcing_adapter_equals_primitives_rollout():
    """The action-space adapter integrates the same DMP as DiscreteDMP.rollout_batch."""
    d = DiscreteDMP(1, 10, tau=1.0, y0=[0.0], g=[1.0])
    f = ForcingNoiseDMP(d, 0.01, 1.0, lambda y, yd, ydd: -yd[:, 1:] ** 2)
    th = np.random.default_rng(0).standard_normal((3, 10))
    y, yd, ydd = f.trajectories(th)
    rb = d.rollout_batch(thetas=th, dt=0.01, duration=1.0)
    np.testing.assert_allclose(y, rb.y[..., 0], atol=1e-10)
    np.testing.assert_allclose(yd, rb.yd[..., 0], atol=1e-10)
    np.testing.assert_allclose(ydd, rb.ydd[..., 0], atol=1e-8)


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


@pytest.mark.parametrize("name", ["gradient-angle", "probability-matching", "viapoint", "dmp1d"])
def test_quick_study_writes_csv_png_summary(name, tmp_path):
    main([name, "--seeds", "2", "--out", str(tmp_path), "--workers", "1", "--quick"])
    with open(tmp_path / f"{name}.csv") as f:
        rows = list(csv.DictReader(f))
    cols = ["method", "problem", "seed", "samples", "angle_deg"] if name == "gradient-angle" else \
        ["method", "seed", "episode", "return"]
    assert list(rows[0].keys()) == cols
    assert (tmp_path / f"{name}.png").stat().st_size > 1000
    summary = (tmp_path / f"{name}_summary.txt").read_text()
    if name == "gradient-angle":
        # LSTD-Q with the exact critic basis is within 10 degrees after 50 episodes
        a = [float(r["angle_deg"]) for r in rows if r["method"] == "nac-lstdq" and r["samples"] == "50"]
        assert np.median(a) < 10, a
    elif name == "probability-matching":
        pm = [float(r["return"]) for r in rows if r["method"] == "probability-matching" and r["episode"] == "900"]
        assert min(pm) > 0.99 / np.sqrt(2)  # within 1 % of the optimum after 9 iterations
    else:
        assert "method" in summary


def test_unknown_study_is_an_error():
    with pytest.raises(LearnerError, match="unknown study"):
        get_study("cartpol")
    assert "cartpole" in STUDY_NAMES
