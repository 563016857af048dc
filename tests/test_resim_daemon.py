"""--resim of a daemon log is identical: the commands that changed the run are in the log (issue 11).

An in-process daemon (Zenoh on loopback, fast mode) runs a skill; the test thread is the
loop's thread and ticks by hand, and each command comes from another thread and is applied
at the loop's safe point, as from a client. The run under test starts *after* another run
(the robot moving: q̇0 != 0, simulated time != 0) and gets set g, set of a learnable,
pause, resume, an external event, a hot-swap load, a hold and its release. Its log
re-simulates with a difference of exactly 0.0; the same log with one command record
removed or changed does not; a record --resim does not know is a located error.
"""
from __future__ import annotations

import json
import threading

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from motorik.robots import load_robot
from motorik.runtime.io import endpoint, free_port, open_session
from motorik.runtime.io.errors import WireError
from motorik.runtime.io.log.metadata import read_metadata
from motorik.runtime.loop.tick import RuntimeConfig
from motorik.runtime.service.daemon import Daemon
from motorik.runtime.service.resim import resimulate

PATROL = """skill: patrol
robot: panda
learnable:
  switch: {{init: 0.9, low: 0.5, high: 1.0}}
primitives:
  go: {{joints: [0, 1], discrete: {{goal: [{g}, -0.5], duration: 0.3}}}}
  back: {{joints: [0, 1], discrete: {{goal: [-0.2, -0.9], duration: 0.3}}}}
automaton:
  modes:
    go: {{active: [go], exits: [{{to: back, when: {{event: flip}}}}, {{to: rest, when: {{event: finish}}}}]}}
    back: {{active: [back], exits: [{{to: go, when: {{phase: {{back: switch}}}}}}]}}
    rest: {{active: [back], final: true}}
"""
LONG_COMMENT = "".join(f"# line {i} of a comment that makes the source longer than one event\n" for i in range(150))


def tick(d, n=1):
    for _ in range(n):
        d.runtime.tick()
        d._between()


def from_client(d, verb, body):
    """A command from another thread, applied at the loop's next safe point while this thread ticks."""
    box = {}

    def call():
        try:
            box["r"] = d.handle(verb, body)
        except BaseException as exc:  # noqa: BLE001 - re-raised below, in the test's thread
            box["e"] = exc

    t = threading.Thread(target=call)
    t.start()
    while t.is_alive():
        tick(d)
    t.join()
    if "e" in box:
        raise box["e"]
    return box["r"]


@pytest.fixture(scope="module")
def daemon_log(tmp_path_factory):
    """(the log of a run with every kind of command, the log of the run before it)."""
    skills = tmp_path_factory.mktemp("skills")
    (skills / "patrol.yaml").write_text(PATROL.format(g=0.3))
    session = open_session(listen=endpoint(free_port()))
    d = Daemon(load_robot("panda"), session, skill_dirs=[skills], log_dir=str(tmp_path_factory.mktemp("logs")),
               config=RuntimeConfig(realtime=False))
    try:
        tick(d, 37)  # idling: the run below starts at t != 0
        from_client(d, "load", {"path": "patrol.yaml", "start": True})
        tick(d, 100)
        # changed in this run, so the next run starts with them (metadata 'skill_state')
        from_client(d, "set", {"name": "switch", "value": 0.8})
        from_client(d, "set", {"primitive": "back", "param": "tau", "value": 0.25})
        tick(d, 17)
        from_client(d, "pause", {})
        from_client(d, "event", {"name": "flip"})  # still pending at the next start
        tick(d, 2)
        first = d.log_path
        r = from_client(d, "start", {})  # again, from the moving robot: a new log, q̇0 != 0
        assert r["did"] == "started skill 'patrol' again from the robot's current state"
        tick(d, 60)
        from_client(d, "set", {"primitive": "go", "param": "g", "value": [0.1, -0.3]})
        tick(d, 41)
        from_client(d, "set", {"name": "switch", "value": 0.7})
        tick(d, 23)
        from_client(d, "event", {"name": "flip"})
        tick(d, 80)
        from_client(d, "pause", {})
        tick(d, 30)
        from_client(d, "event", {"name": "flip"})  # seen when the skill resumes
        from_client(d, "resume", {})
        tick(d, 55)
        from_client(d, "set", {"primitive": "back", "param": "tau", "value": 0.4})
        tick(d, 20)
        # hot swap of the running skill; its source (with a long comment) is logged in parts
        r = from_client(d, "load", {"yaml": PATROL.format(g=0.45) + LONG_COMMENT})
        assert r["reloaded"] is True
        tick(d, 90)
        d.hold("test: hold")
        tick(d, 25)
        from_client(d, "resume", {})
        tick(d, 3)
        from_client(d, "event", {"name": "flip"})
        tick(d, 150)
        second = d.log_path
        from_client(d, "stop", {})
        yield second, first
    finally:
        d.close()
        session.close()


def rewrite(src, dst, edit=lambda topic, data: data, edit_meta=lambda meta: meta):
    """Copy an MCAP log message by message; ``edit(topic, payload)`` returns the payload to keep,
    or None; ``edit_meta(dict)`` the metadata record's keys to keep."""
    with open(src, "rb") as f, open(dst, "wb") as out:
        w = Writer(out)
        w.start(profile="", library="test")
        for record in make_reader(f).iter_metadata():
            w.add_metadata(record.name, edit_meta(dict(record.metadata)))
        f.seek(0)
        schemas, channels = {}, {}
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, schemas[schema.id],
                                                          dict(channel.metadata))
            data = edit(channel.topic, message.data)
            if data is not None:
                w.add_message(channels[channel.id], message.log_time, data, message.publish_time, message.sequence)
        w.finish()


def command_events(path):
    with open(path, "rb") as f:
        out = []
        for _, channel, message in make_reader(f).iter_messages():
            ev = json.loads(message.data)
            if channel.topic.endswith("events") and ev.get("kind") == "command":
                out.append(json.loads(ev["message"]))
        return out


def test_resim_of_a_daemon_log_with_commands_is_identical(daemon_log):
    path, _ = daemon_log
    meta = read_metadata(path)
    assert meta["t_start"] > 0.1 and max(map(abs, meta["qd0"])) > 1e-3  # started from a moving robot
    assert meta["skill_state"]["parameters"] == {"switch": 0.8} and meta["skill_state"]["primitives"]["back"]["tau"] == 0.25
    assert meta["pending_events"] == ["flip"]
    events = command_events(path)
    verbs = [c["verb"] for c in events if c.get("part", 0) == 0]
    assert verbs == ["set", "set", "event", "pause", "event", "resume", "set", "load", "hold", "resume", "event"]
    assert max(c.get("parts", 1) for c in events) >= 3  # the hot-swap load, in parts
    report = resimulate(path)
    assert report.records > 600
    assert report.max_diff == 0.0 and report.label_mismatches == 0, report.line()


def test_resim_of_the_run_before_is_identical(daemon_log):
    _, first = daemon_log
    report = resimulate(first)
    assert report.records >= 120
    assert report.max_diff == 0.0 and report.label_mismatches == 0, report.line()


def _drop(verb):
    def edit(topic, data):
        if topic.endswith("events"):
            ev = json.loads(data)
            if ev.get("kind") == "command" and json.loads(ev["message"])["verb"] == verb:
                return None  # every part of a long one
        return data
    return edit


def _change_value(topic, data):
    if topic.endswith("events"):
        ev = json.loads(data)
        if ev.get("kind") == "command":
            cmd = json.loads(ev["message"])
            if cmd["verb"] == "set" and cmd["body"].get("param") == "g":
                cmd["body"]["value"] = [0.11, -0.3]
                ev["message"] = json.dumps(cmd)
                return json.dumps(ev).encode()
    return data


@pytest.mark.parametrize("what", ["pause", "load", "hold", "set g changed"])
def test_a_log_with_a_command_removed_or_changed_is_different(daemon_log, tmp_path, what):
    path, _ = daemon_log
    broken = tmp_path / "broken.mcap"
    rewrite(path, broken, _change_value if what == "set g changed" else _drop(what))
    report = resimulate(broken)
    assert report.max_diff > 0.0 or report.label_mismatches, report.line()


@pytest.mark.parametrize("key", ["qd0", "t_start", "skill_state"])
def test_a_log_without_a_start_value_is_different(daemon_log, tmp_path, key):
    path, _ = daemon_log
    broken = tmp_path / "broken.mcap"
    rewrite(path, broken, edit_meta=lambda meta: {k: v for k, v in meta.items() if k != key})
    report = resimulate(broken)
    assert report.max_diff > 0.0 or report.label_mismatches, report.line()


def test_an_unknown_command_record_is_a_located_error(daemon_log, tmp_path):
    path, _ = daemon_log

    def edit(topic, data):
        if topic.endswith("events"):
            ev = json.loads(data)
            if ev.get("kind") == "command" and json.loads(ev["message"])["verb"] == "pause":
                ev["message"] = ev["message"].replace('"pause"', '"teleport"')
                return json.dumps(ev).encode()
        return data

    broken = tmp_path / "unknown.mcap"
    rewrite(path, broken, edit)
    with pytest.raises(WireError, match=r"unknown\.mcap: command event at t=.*'teleport' is not a command --resim"):
        resimulate(broken)


def test_a_missing_part_of_a_long_command_is_a_located_error(daemon_log, tmp_path):
    path, _ = daemon_log

    def edit(topic, data):
        if topic.endswith("events"):
            ev = json.loads(data)
            if ev.get("kind") == "command" and json.loads(ev["message"]).get("part") == 1:
                return None
        return data

    broken = tmp_path / "torn.mcap"
    rewrite(path, broken, edit)
    with pytest.raises(WireError, match=r"torn\.mcap: command event at t=.*: command part 2 of \d+ out of order"):
        resimulate(broken)
