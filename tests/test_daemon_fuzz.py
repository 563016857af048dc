"""Arbitrary command bodies never break the daemon: each gets a located error or a result."""
from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motorik.robots import load_robot
from motorik.runtime.io import endpoint, free_port, open_session
from motorik.runtime.service.daemon import VERBS, Daemon
from motorik.runtime.loop.tick import RuntimeConfig
from motorik.errors import MotorikError

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=10,
)
field_names = st.sampled_from(["path", "yaml", "start", "name", "value", "primitive", "param", "g", "x"]) | st.text(max_size=6)
bodies = st.dictionaries(field_names, json_values, max_size=4)
# sometimes a valid load, so that later commands also meet a loaded and a running skill
valid = st.sampled_from([{"path": "reach.yaml"}, {"path": "fork_join.yaml", "start": True},
                         {"primitive": "reach", "param": "g", "value": [0.5, 0.05, 0.4]}, {"name": "grasped"}])


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    session = open_session(listen=endpoint(free_port()))
    d = Daemon(load_robot("panda"), session, skill_dirs=[os.path.join(ROOT, "skills")],
               log_dir=str(tmp_path_factory.mktemp("logs")), config=RuntimeConfig(realtime=False))
    yield d
    d.close()
    session.close()


# fixed seed, bounded examples: a regression test, not an open-ended search
@settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(verb=st.sampled_from(VERBS), body=bodies | valid, ticks=st.integers(0, 3))
def test_any_body_gets_a_result_or_a_located_error(daemon, verb, body, ticks):
    try:
        result = daemon.handle(verb, dict(body))
        assert isinstance(result, dict)
    except Exception as exc:  # noqa: BLE001 - the property: only our located error families
        assert isinstance(exc, MotorikError), f"{verb} {body!r} -> {type(exc).__name__}: {exc}"
    for _ in range(ticks):  # the loop goes on between commands
        daemon.runtime.tick()
    assert daemon.handle("status", {})["state"] in ("idle", "loaded", "running", "paused", "holding", "done", "fault")
