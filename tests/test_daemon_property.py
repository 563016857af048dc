"""Generated load / swap / set / start sequences against a daemon process never take it down (issue 24).

The finding: while skill ``x`` ran, a ``load`` of an ``x`` with ``duration: 1.0e+300`` made the
tick raise and the daemon exit 1; at ``start`` the same value was an ``internal`` error. The
property, over a daemon on tcp/127.0.0.1 (its I/O process, real time, logging on): after
every command the daemon runs, every reply is a success or a located error (never
``internal``), and its stderr holds no traceback. A fixed-seed regression of 100 sequences
here; ``bench/abuse.py --property 10000`` runs the campaign's 10 000.
"""
import signal

from hypothesis import HealthCheck, Phase, given, settings

from command_strategies import judge, send, sequences
from test_daemon import start_daemon, stop

import pytest


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    proc, session = start_daemon(tmp_path_factory.mktemp("logs"), "-q")
    yield proc, session
    session.close()
    stop(proc, signal.SIGTERM)
    err = proc.stderr.read()
    assert proc.returncode == 0 and "Traceback" not in err, err


@settings(max_examples=100, deadline=None, derandomize=True, phases=[Phase.explicit, Phase.generate],
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large])
@given(seq=sequences)
def test_every_reply_is_a_result_or_a_located_error_and_the_daemon_lives(daemon, seq):
    proc, session = daemon
    for verb, body in seq:
        _, exc = send(session, verb, body)
        assert not judge(verb, exc), judge(verb, exc)
        assert proc.poll() is None, f"the daemon exited ({proc.returncode}) after {verb} {body}"
    status, exc = send(session, "status", {})
    assert exc is None and status["state"] in ("idle", "loaded", "running", "paused", "holding", "done", "fault")
