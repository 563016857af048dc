"""DiscreteDMP.rollout_batch(forcing_noise=...): per-sample noise on the forcing value (the
hook the action-space DMP study, Fig. 3.8, explores with)."""

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, PrimitiveError


def _dmp(**kw):
    return DiscreteDMP(2, 8, tau=0.8, y0=[0.0, 1.0], g=[1.0, -0.5], **kw)


@pytest.mark.parametrize("scaled", [False, True], ids=["fixed-amplitude", "goal-scaled"])
def test_zero_noise_is_the_plain_rollout(scaled):
    d = _dmp(scale_reference=[1.0, -1.5] if scaled else None)
    th = np.random.default_rng(0).standard_normal((3, d.n_params))
    plain = d.rollout_batch(thetas=th, dt=0.01, duration=1.0)
    T = plain.t.size
    noisy = d.rollout_batch(thetas=th, dt=0.01, duration=1.0, forcing_noise=np.zeros((3, T, 2)))
    for a, b in ((plain.y, noisy.y), (plain.yd, noisy.yd), (plain.ydd, noisy.ydd)):
        np.testing.assert_allclose(a, b, atol=1e-10, rtol=0)


@pytest.mark.parametrize("scaled", [False, True], ids=["fixed-amplitude", "goal-scaled"])
def test_noise_in_the_basis_span_equals_shifted_weights(scaled):
    """Noise w_k = basis_k . delta on the forcing value is the same movement as weights
    theta + delta: the hook adds to exactly the forcing value the weights produce."""
    d = _dmp(scale_reference=[1.0, -1.5] if scaled else None)
    rng = np.random.default_rng(1)
    th = rng.standard_normal((2, d.n_params))
    delta = rng.standard_normal((2, 2, d.n_basis))  # (B, n, n_basis)
    basis = d.forcing_basis(dt=0.01, duration=1.0)  # (T, n_basis)
    noise = np.einsum("tj,bdj->btd", basis, delta)
    a = d.rollout_batch(thetas=th, dt=0.01, duration=1.0, forcing_noise=noise)
    b = d.rollout_batch(thetas=th + delta.reshape(2, -1), dt=0.01, duration=1.0)
    np.testing.assert_allclose(a.y, b.y, atol=1e-10, rtol=0)
    np.testing.assert_allclose(a.ydd, b.ydd, atol=1e-8, rtol=0)


def test_bad_noise_shape_is_refused():
    d = _dmp()
    with pytest.raises(PrimitiveError, match=r"forcing_noise: expected shape \(B, 101, 2\)"):
        d.rollout_batch(dt=0.01, duration=1.0, forcing_noise=np.zeros((1, 100, 2)))
    with pytest.raises(PrimitiveError, match="batch sizes disagree"):
        d.rollout_batch(thetas=np.zeros((2, d.n_params)), dt=0.01, duration=1.0, forcing_noise=np.zeros((3, 101, 2)))
