"""Muscles that only pull (lab/control/muscles.py, proposal (4.18)-(4.21)) through the bounded solver.

Properties (each could fail), the planar two-link arm on DART driven by antagonistic pairs:
- without bounds the solver returns (4.21), which pushes with some muscle (negative forces);
- with the pull-only bounds every muscle force is >= 0, the joints get the same torques (the
  task is met), the forces are the least-squares non-negative ones (the pulling muscle of each
  pair alone, closed form), and the arm tracks its reach;
- a muscle tone ``u >= 5 N`` holds too, with the same joint torques.
"""
from __future__ import annotations

import numpy as np
import pytest

from motorik.robots import load_robot
from lab.control.muscles import reach_with_muscles

LEVERS = np.array([0.05, 0.04])  # [m]


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")


def test_muscles_only_pull_and_the_task_is_met(planar2):
    run = reach_with_muscles(planar2, lever_arms=LEVERS, duration=1.6)
    assert run.u_unbounded.min() < -10.0  # (4.21) pushes [N]
    assert run.u.min() >= 0.0
    np.testing.assert_allclose(run.tau, run.tau_unbounded, atol=1e-4 * np.abs(run.tau_unbounded).max())
    tau = run.tau
    closed = np.stack([np.maximum(0, -tau[:, 0] / LEVERS[0]), np.maximum(0, tau[:, 0] / LEVERS[0]),
                       np.maximum(0, -tau[:, 1] / LEVERS[1]), np.maximum(0, tau[:, 1] / LEVERS[1])], axis=1)
    np.testing.assert_allclose(run.u, closed, atol=1e-9 * np.abs(closed).max())
    assert np.abs(run.q - run.q_ref).max() < 1e-3  # [rad]


def test_a_muscle_tone_is_kept(planar2):
    run = reach_with_muscles(planar2, lever_arms=LEVERS, duration=0.5, tone=5.0)
    assert run.u.min() >= 5.0 - 1e-9
    np.testing.assert_allclose(run.tau, run.tau_unbounded, atol=1e-4 * np.abs(run.tau_unbounded).max())
