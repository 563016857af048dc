"""Every bad input gets a PrimitiveError naming what is wrong; nothing is dropped."""

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, PrimitiveError, RhythmicDMP
from motorik.errors import MotorikError


def good():
    t = np.arange(101) * 1e-2
    return t, np.stack([t**2, np.sin(t)], axis=1)


def test_error_family():
    assert issubclass(PrimitiveError, MotorikError) and issubclass(PrimitiveError, ValueError)


@pytest.mark.parametrize("mutate, message", [
    (lambda t, y: (t[::-1], y), "not strictly increasing at sample 1"),
    (lambda t, y: (np.r_[t[:50], t[49], t[51:]], y), r"not strictly increasing at sample 50 \(t\[49\]"),
    (lambda t, y: (t[:5], y[:5]), "too short, 5 samples; need at least 50"),
    (lambda t, y: (t, np.where(np.arange(101)[:, None] == 7, np.nan, y)), r"y: non-finite value nan at index \(7, 0\)"),
    (lambda t, y: (np.r_[t[:-1], np.inf], y), "t: non-finite value inf at index"),
    (lambda t, y: (t, y[:-1]), "t has 101 samples but y has 100 rows"),
    (lambda t, y: (t.reshape(-1, 1), y), r"t: expected shape \(any\)"),
    (lambda t, y: (t, np.ones_like(y) * 0.3), "does not move"),
    (lambda t, y: (t, y[:, :0]), "no dimensions"),
    (lambda t, y: (t, [["a", "b"]] * 101), "y: expected an array of numbers"),
    (lambda t, y: (t, y[:, :, None]), r"y: expected shape \(T, n\) or \(T,\), got \(101, 2, 1\)"),
])
def test_bad_demonstrations(mutate, message):
    t, y = mutate(*good())
    with pytest.raises(PrimitiveError, match=message):
        DiscreteDMP.fit(t, y, n_basis=50)


def test_bad_derivatives_and_multi_demo_shapes():
    t, y = good()
    with pytest.raises(PrimitiveError, match=r"yd: expected shape \(101, 2\) like y"):
        DiscreteDMP.fit(t, y, yd=np.zeros((101, 3)), n_basis=20)
    with pytest.raises(PrimitiveError, match="demonstration 1 y: has 1 dimensions"):
        DiscreteDMP.fit([t, t], [y, y[:, :1]], n_basis=20)
    with pytest.raises(PrimitiveError, match="demonstration 1 t: not strictly increasing"):
        DiscreteDMP.fit([t, t[::-1]], [y, y], n_basis=20)
    with pytest.raises(PrimitiveError, match="expected a list of 2 demonstrations"):
        DiscreteDMP.fit([t, t], y, n_basis=20)
    with pytest.raises(PrimitiveError, match="method"):
        DiscreteDMP.fit(t, y, n_basis=20, method="magic")
    with pytest.raises(PrimitiveError, match="goal_scaling"):
        DiscreteDMP.fit(t, y, n_basis=20, goal_scaling="yes")


def test_bad_parameters_and_steps():
    dmp = DiscreteDMP(2, 10)
    with pytest.raises(PrimitiveError, match=r"theta: expected 20 values"):
        dmp.theta = np.zeros(19)
    with pytest.raises(PrimitiveError, match=r"g: expected shape \(2,\)"):
        dmp.g = [1.0, 2.0, 3.0]
    with pytest.raises(PrimitiveError, match="g: non-finite"):
        dmp.g = [np.nan, 0.0]
    with pytest.raises(PrimitiveError, match="tau: expected a positive"):
        dmp.tau = 0.0
    with pytest.raises(PrimitiveError, match="dt: expected a positive step"):
        dmp.step(0.0)
    with pytest.raises(PrimitiveError, match="coupling: expected a finite number >= 0"):
        dmp.step(1e-3, coupling=-0.1)
    with pytest.raises(PrimitiveError, match="coupling"):
        dmp.step(1e-3, coupling=float("nan"))
    with pytest.raises(PrimitiveError, match=r"thetas: expected shape \(B, 20\)"):
        dmp.rollout_batch(thetas=np.zeros((3, 19)))
    with pytest.raises(PrimitiveError, match="batch sizes disagree"):
        dmp.rollout_batch(thetas=np.zeros((3, 20)), goals=np.zeros((4, 2)))
    with pytest.raises(PrimitiveError, match="n_basis: expected an integer >= 1"):
        DiscreteDMP(2, 0)
    with pytest.raises(PrimitiveError, match="n_dims"):
        DiscreteDMP(2.5)
    # a rejected value leaves the primitive unchanged
    assert np.array_equal(dmp.g, np.zeros(2)) and dmp.tau == 1.0


@pytest.mark.parametrize("cls, name, derived", [(DiscreteDMP, "y0", True), (DiscreteDMP, "g", True),
                                                (RhythmicDMP, "g", True), (RhythmicDMP, "amplitude", True),
                                                (RhythmicDMP, "y0", False), (RhythmicDMP, "yd0", False)])
def test_vector_parameters_validate_copy_and_rederive(cls, name, derived):
    """The one descriptor behind every vector parameter: a copy out, a checked (n,) in (a
    scalar broadcasts), named errors, and a new value reaches the next step exactly when the
    attractor depends on it."""
    dmp = cls(2, 10, theta=np.linspace(-1, 1, 20))
    before = getattr(dmp, name)
    before[:] = 7.0  # a copy: changing it changes nothing
    assert not np.array_equal(getattr(dmp, name), before)
    with pytest.raises(PrimitiveError, match=rf"^{name}: expected shape \(2,\)"):
        setattr(dmp, name, [1.0, 2.0, 3.0])
    setattr(dmp, name, 0.25)
    assert np.array_equal(getattr(dmp, name), [0.25, 0.25])
    ref = dmp.copy()
    dmp.step(1e-3), ref.step(1e-3)
    setattr(dmp, name, [0.5, -0.5])
    moved = not np.array_equal(dmp.step(1e-3)[2], ref.step(1e-3)[2])
    assert moved == derived
