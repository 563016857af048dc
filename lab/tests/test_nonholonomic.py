"""A non-holonomic robot under the same Gauss solver (lab/control/mobile_base.py, proposal 4.5.2 item 1).

Properties (each could fail), a differential-drive base carrying the Panda, 3 s on an arc:
- rolling without slipping is one more level ``A_φ q̈ = b_φ``: the ground force the controller's
  solve predicts is the one the constrained plant produces (to round-off), and the plant never
  slips (lateral velocity 0);
- the base's look-ahead point follows the path and the hand its reach, both within 0.1 mm;
- a path that moves the base sideways is reported with its time and lateral speed, before
  anything moves; the solver refuses a rank-deficient actuation map unless told it is
  underactuated.
"""
from __future__ import annotations

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime.control.errors import ControlError
from motorik.runtime.control.gauss import GaussSolver
from lab.control.mobile_base import ArcPath, MobileManipulator, NonholonomicPathError, drive_and_reach


@pytest.fixture(scope="module")
def arm():
    return load_robot("panda").model


@pytest.fixture(scope="module")
def run(arm):
    return drive_and_reach(arm, ArcPath(radius=1.0, speed=0.3), duration=3.0)


def test_the_constraint_force_is_the_one_the_plant_produces(run):
    assert np.abs(run.ground_force).max() > 1.0  # [N] the ground really holds the base on its arc
    np.testing.assert_allclose(run.predicted_ground_force, run.ground_force, atol=1e-9)
    assert np.abs(run.lateral_velocity).max() < 1e-12


def test_the_base_follows_its_path_while_the_hand_reaches(run):
    assert run.q[-1, 2] > 0.5  # [rad] it turned along the arc
    assert run.base_error.max() < 1e-4 and run.hand_error.max() < 1e-4  # [m]
    assert np.abs(run.u[:, :2]).max() < 5.0 and np.abs(run.u[:, 2:9]).max() < 87.0  # wheel and arm torques [N m]


def test_a_sideways_path_is_reported_not_bent(arm):
    with pytest.raises(NonholonomicPathError, match=r"base path: at t=0\.\d+ s it moves sideways at .* m/s \(heading 0 rad\); "
                                                    r"rolling without slipping allows no lateral velocity"):
        drive_and_reach(arm, ArcPath(sideways=True), duration=1.0)


def test_rank_deficient_actuation_needs_to_be_declared(arm):
    D = MobileManipulator(arm).actuation(0.3)[:, :-1]  # without the ground's force: no lateral actuation
    with pytest.raises(ControlError, match="must have full row rank 10 .* pass underactuated=True"):
        GaussSolver(10, "I", actuation=D)
    assert GaussSolver(10, "I", actuation=D, underactuated=True).m == 9
