"""An underactuated robot as a Gauss problem (lab/control/underactuated.py, proposal 4.5.2 item 2).

Properties (each could fail), the cart-pole on DART with the hinge unpowered (a zero row of D):
- with the task on the passive hinge (``A = [0, 1]``) the solver's cart force gives the pole
  exactly the commanded acceleration (residual ~0), and pole and cart come to rest upright
  from a 0.3 rad tilt within 6 s; the hinge's torque is exactly zero throughout;
- without control the pole falls.
"""
from __future__ import annotations

import numpy as np
import pytest

from lab.control.underactuated import balance, cartpole


@pytest.fixture(scope="module")
def robot():
    return cartpole()


def test_the_cart_pole_is_balanced_through_the_coupling(robot):
    run = balance(robot, q0=(0.3, -0.3), duration=6.0)
    assert np.all(run.tau[:, 1] == 0.0)  # the hinge gets nothing
    assert run.residual.max() < 1e-9  # [rad/s²] the passive joint's task is met through the coupling
    assert abs(run.q[-1, 1]) < 1e-3 and abs(run.q[-1, 0]) < 5e-3  # upright, back at the start [rad, m]
    assert np.abs(run.tau[:, 0]).max() < robot.model.tau_max[0]  # within the cart's 50 N


def test_without_control_the_pole_falls(robot):
    run = balance(robot, q0=(0.0, 0.05), duration=1.5, control=False)
    assert abs(run.q[-1, 1]) > 1.0
