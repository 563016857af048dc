"""A discrete DMP's goal scaling per dimension, ``a = (g - y0) / ref`` where a reference
displacement is set and 1 where it is NaN: the one-goal path (floats, every start and set)
equals numpy's batched path bit for bit, a zero reference included (numpy's inf/nan)."""
import numpy as np

from motorik.primitives import DiscreteDMP


def test_one_goal_scaling_equals_the_batched_path_bit_for_bit():
    rng = np.random.default_rng(7)
    for trial in range(200):
        n = int(rng.integers(1, 8))
        ref = rng.normal(size=n) * 10.0 ** rng.integers(-6, 3, size=n)
        ref[rng.random(n) < 0.3] = np.nan  # fixed-amplitude dimensions
        dmp = DiscreteDMP(n, 5, y0=rng.normal(size=n), g=rng.normal(size=n), scale_reference=ref)
        g = rng.normal(size=n) * 10.0 ** rng.integers(-3, 3)
        one = dmp._amplitude(g)
        batched = dmp._amplitude(g[None, :])[0]
        assert one.shape == (n,) and np.array_equal(one, batched), (trial, one, batched)


def test_a_zero_reference_gives_numpys_inf_not_an_exception():
    dmp = DiscreteDMP(2, 5, y0=[0.0, 0.0], g=[1.0, 1.0], scale_reference=[1.0, 2.0])
    dmp._ref = np.array([0.0, 2.0])  # as a fit with goal_scaling=True and no displacement leaves it
    with np.errstate(divide="ignore", invalid="ignore"):
        a = dmp._amplitude(np.array([1.0, 1.0]))
        b = dmp._amplitude(np.array([[1.0, 1.0]]))[0]
    assert np.array_equal(a, b) and np.isinf(a[0]) and a[1] == 0.5
