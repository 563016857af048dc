"""The campaign over the wire: hostile loads, paths and bodies against a daemon process (issue 17).

Every case ends as an error reply that names its limit or says 'forbidden'; the daemon
answers `status` throughout (even while a load is being checked) and its stderr holds no
traceback. The loop's rate under these loads is measured by bench/abuse.py, not here.
"""
import json
import signal
import threading

import pytest

from abuse_cases import HOSTILE, naming_file, surrogate_name, toggles
from motorik.runtime.io import CommandError, Keys, call
from test_daemon import LOAD_TIMEOUT, start_daemon, stop


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    proc, session = start_daemon(tmp_path_factory.mktemp("logs"))
    yield proc, session
    session.close()
    stop(proc, signal.SIGTERM)
    err = proc.stderr.read()
    assert "Traceback" not in err, err


def refused(session, body):
    with pytest.raises(CommandError) as info:
        call(session, "panda", "load", body, timeout=LOAD_TIMEOUT)
    return info.value


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_load_is_refused_naming_its_limit(daemon, case):
    _, session = daemon
    make, limit = HOSTILE[case]
    exc = refused(session, {"yaml": make()})
    assert limit in str(exc) and exc.code in ("bad_request", "too_large"), str(exc)
    assert call(session, "panda", "status")["state"] in ("idle", "loaded")


def test_paths_outside_the_skill_directories_are_forbidden(daemon):
    _, session = daemon
    for body in ({"path": "../../../../etc/passwd"}, {"path": "/etc/shadow"},
                 {"yaml": naming_file("/etc/shadow")}, {"yaml": naming_file("/proc/self/environ")}):
        exc = refused(session, body)
        assert exc.code == "forbidden" and "is forbidden" in str(exc) and "JSON" not in str(exc), str(exc)


def test_a_lone_surrogate_is_a_located_error_and_replies_stay_json(daemon):
    _, session = daemon
    exc = refused(session, {"yaml": surrogate_name()})
    assert exc.code == "bad_request" and str(exc).startswith("<cmd/load>:1:8: lone surrogate")
    assert call(session, "panda", "status")["state"] in ("idle", "loaded")


def test_status_is_answered_while_a_load_is_being_checked(daemon):
    _, session = daemon
    order, errors = [], []

    def slow_load():  # a 2^20-marking Petri net: the checker explores it for a second or more
        try:
            call(session, "panda", "load", {"yaml": toggles(20)}, timeout=LOAD_TIMEOUT)
        except CommandError as exc:
            errors.append(exc)
        order.append("load")

    t = threading.Thread(target=slow_load)
    t.start()
    try:
        while not order:  # keep asking: every status must come back before the load does
            call(session, "panda", "status", timeout=LOAD_TIMEOUT)
            order.append("status")
    finally:
        t.join()
    assert order[0] == "status" and order[-1] == "load", order
    assert not errors or errors[0].code == "limit"  # on a very busy host the check may hit its time limit


def test_a_body_over_the_size_limit_is_refused_before_decoding(daemon):
    _, session = daemon
    replies = list(session.get(Keys("panda").cmd("load"), payload=b" " * (5 << 20), timeout=LOAD_TIMEOUT))
    assert len(replies) == 1 and replies[0].err is not None  # one reply, no trailing timeout
    err = json.loads(replies[0].err.payload.to_bytes())
    assert err["code"] == "too_large" and "BODY_BYTES" in err["message"]
