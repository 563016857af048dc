"""PrimitiveLibrary: storage, invariant matching, add_if_novel."""

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, PrimitiveError, PrimitiveLibrary, RhythmicDMP


def mj(t, T):
    x = np.clip(t / T, 0.0, 1.0)
    return 10 * x**3 - 15 * x**4 + 6 * x**5


def curve_demo():
    t = np.arange(1001) * 1e-3
    x = mj(t, 1.0)
    return t, np.stack([x, 0.4 * np.sin(np.pi * x), x**2], axis=1)


def other_demo():
    t = np.arange(1001) * 1e-3
    x = mj(t, 1.0)
    return t, np.stack([np.sin(2 * np.pi * x) * 0.3, x, 1 - x], axis=1)


@pytest.fixture
def lib(tmp_path):
    lib = PrimitiveLibrary(tmp_path / "lib")
    lib.add("curve", DiscreteDMP.fit(*curve_demo()))
    lib.add("other", DiscreteDMP.fit(*other_demo()))
    return lib


def test_add_get_names(lib, tmp_path):
    assert lib.names() == ["curve", "other"] and len(lib) == 2 and "curve" in lib
    again = PrimitiveLibrary(tmp_path / "lib")  # a new object on the same directory
    assert np.array_equal(again.get("curve").theta, lib.get("curve").theta)
    with pytest.raises(PrimitiveError, match="already in library"):
        lib.add("curve", lib.get("other"))
    with pytest.raises(PrimitiveError, match="no primitive 'nope'"):
        lib.get("nope")
    with pytest.raises(PrimitiveError, match="not a valid primitive name"):
        lib.add("../escape", lib.get("curve"))


def test_match_finds_rescaled_retimed_copy_and_rejects_a_different_one(lib):
    copy = lib.get("curve")
    copy.y0 = copy.y0 + np.array([0.5, -1.0, 2.0])
    copy.g = copy.y0 + np.array([3.0, 0.5, 2.0]) * (lib.get("curve").g - lib.get("curve").y0)
    copy.tau = 2.7
    name, d = lib.match(copy)
    assert name == "curve" and d < 1e-6  # shape is exactly invariant for goal-scaled dims
    t, y = curve_demo()
    name, d = lib.match((t * 0.4 + 3.0, y * 1.7 - 0.2))  # a trajectory: retimed, rescaled, moved
    assert name == "curve" and d < 1e-3
    # a genuinely different movement is far from both
    t2 = np.arange(501) * 2e-3
    x = mj(t2, 1.0)
    different = (t2, np.stack([np.cos(3 * x), x**3, np.sin(5 * x)], axis=1))
    _, d = lib.match(different)
    assert d > 0.2


def test_add_if_novel(lib):
    near = lib.get("curve")
    near.g = near.g * 1.5
    assert lib.add_if_novel("curve_variant", near, threshold=0.05) == ("curve", False)
    t2 = np.arange(1001) * 1e-3
    x = mj(t2, 1.0)
    new = DiscreteDMP.fit(t2, np.stack([x**3, np.sin(4 * x), -x], axis=1))
    assert lib.add_if_novel("other", new, threshold=0.05) == ("other_2", True)
    assert lib.names() == ["curve", "other", "other_2"]
    assert lib.match(new)[0] == "other_2"


def test_rhythmic_entries_and_dimension_filter(lib):
    t = np.arange(3001) * 1e-3
    osc = RhythmicDMP.fit(t, np.stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t), np.sin(4 * np.pi * t)], axis=1))
    lib.add("osc", osc)
    faster = osc.copy()
    faster.period = 0.5
    faster.amplitude = 3.0
    assert lib.match(faster)[0] == "osc"
    with pytest.raises(PrimitiveError, match="no primitive with 1 dimensions"):
        lib.match(DiscreteDMP(1, 5, g=[1.0]))
