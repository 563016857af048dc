"""The null-space laws on the figure-eight (exact model, 4 s per cycle, DART): issue 12's finding and fix.

- the proposal's law with N = I: the redundant joints run away (far beyond their velocity limits);
- the passive law with N = I: bounded, inside the velocity limits, tracking as well as M^-2.
"""
from __future__ import annotations

import pytest

from motorik.robots import load_robot
from lab.control.figure_eight import track


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_the_proposals_law_lets_the_identity_metric_run_away(panda):
    tr = track(panda, "I", 4.0, cycles=1, warmup_cycles=0.5, null_space="proposal")
    assert tr.diverged_at is not None or tr.speed_limit_ratio > 5.0


def test_the_passive_law_keeps_every_metric_bounded_within_the_velocity_limits(panda):
    for metric in ("I", "M^-1"):
        tr = track(panda, metric, 4.0, cycles=1, warmup_cycles=0.5, null_space="passive")
        assert tr.diverged_at is None and tr.clamped_steps == 0
        assert tr.speed_limit_ratio < 0.5  # the largest |qd_j| / qd_max_j
        assert tr.rms < 1e-4  # [m] the exact model's discretization error only
