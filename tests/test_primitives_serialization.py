"""save_primitive / load_primitive: exact round trip and versioning."""

import json

import numpy as np
import pytest

from motorik.primitives import (FORMAT, VERSION, DiscreteDMP, PrimitiveError, RhythmicDMP,
                                load_primitive, save_primitive)


def fitted_discrete():
    t = np.arange(1001) * 1e-3
    x = 10 * t**3 - 15 * t**4 + 6 * t**5
    y = np.stack([x, 0.3 * np.sin(np.pi * x), -0.7 * x + 0.1], axis=1)
    return DiscreteDMP.fit(t, y, n_basis=30, channels={"position": 2, "force": 1})


def test_discrete_round_trip_is_exact(tmp_path):
    dmp = fitted_discrete()
    dmp.tau = 1.2345678901234567
    path = save_primitive(tmp_path / "reach.json", dmp)
    back = load_primitive(path)
    assert type(back) is DiscreteDMP
    assert np.array_equal(back.theta, dmp.theta)
    assert np.array_equal(back.y0, dmp.y0) and np.array_equal(back.g, dmp.g)
    assert np.array_equal(back.scale_reference, dmp.scale_reference, equal_nan=True)
    assert back.tau == dmp.tau and back.channel_kinds == dmp.channel_kinds
    assert np.array_equal(back.rollout().y, dmp.rollout().y)
    rec = json.loads(path.read_text())
    assert rec["format"] == FORMAT and rec["version"] == VERSION and rec["type"] == "DiscreteDMP"


def test_rhythmic_round_trip_is_exact(tmp_path):
    t = np.arange(3001) * 1e-3
    dmp = RhythmicDMP.fit(t, np.sin(2 * np.pi * t / 0.75)[:, None] ** 3, n_basis=25)
    dmp.amplitude = 1.5
    dmp.n_cycles = 3
    back = load_primitive(save_primitive(tmp_path / "osc.json", dmp))
    assert type(back) is RhythmicDMP
    assert back.period == dmp.period and back.n_cycles == 3
    assert np.array_equal(back.theta, dmp.theta) and np.array_equal(back.amplitude, dmp.amplitude)
    assert np.array_equal(back.rollout().y, dmp.rollout().y)


def test_bad_files_are_refused_with_the_reason(tmp_path):
    path = save_primitive(tmp_path / "a.json", fitted_discrete())
    rec = json.loads(path.read_text())

    def write(r):
        path.write_text(json.dumps(r))
        return path

    with pytest.raises(PrimitiveError, match="unknown file version 99"):
        load_primitive(write({**rec, "version": 99}))
    with pytest.raises(PrimitiveError, match="missing field.*'theta'"):
        load_primitive(write({k: v for k, v in rec.items() if k != "theta"}))
    with pytest.raises(PrimitiveError, match="unknown field.*'tua'"):
        load_primitive(write({**rec, "tua": 1.0}))
    with pytest.raises(PrimitiveError, match="theta: expected 90 values"):
        load_primitive(write({**rec, "theta": rec["theta"][:-1]}))
    with pytest.raises(PrimitiveError, match="'format'"):
        load_primitive(write({**rec, "format": "something-else"}))
    path.write_text('{"format": "motorik-primitive",\n "version": 1,,}')
    with pytest.raises(PrimitiveError, match=r"a\.json:2:\d+: invalid JSON"):
        load_primitive(path)
    with pytest.raises(PrimitiveError, match="cannot read"):
        load_primitive(tmp_path / "missing.json")
