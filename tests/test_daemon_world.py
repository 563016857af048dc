"""The daemon hosts skills with a scene (issue 21): wipe_table in its world, the log and bus show it.

1. A daemon in a subprocess (Zenoh on loopback, fast mode, its I/O process) loads and starts
   skills/wipe_table.yaml and runs it to done: its log holds the objects' frames on tf, the
   scene update and the hand sensor's wrench channel with the table pushing back (a normal
   force of several N while wiping); the same wrench arrives live on the bus; status names
   the objects; ``replay --resim`` of the log is identical.
2. An in-process daemon (the test thread is the loop's thread) swaps reach -> wipe_table ->
   reach while the robot moves: the robot carries over into each world and never leaves its
   joint position, velocity and torque limits; a start whose world would put the table
   through the hand is refused and nothing changes.
3. Hostile scenes (too many objects, a URDF object, a mesh outside the skill directories)
   get located error replies; the daemon goes on.
"""
from __future__ import annotations

import json
import os
import threading
import time

import numpy as np
import pytest

from motorik.errors import MotorikError
from motorik.robots import load_robot
from motorik.runtime.io import Keys, call, endpoint, free_port, open_session
from motorik.runtime.io.log.mcap_log import read_messages
from motorik.runtime.loop.tick import RuntimeConfig
from motorik.runtime.service.daemon import Daemon
from motorik.runtime.service.resim import resimulate

from test_daemon import ROOT, start_daemon, stop

SKILLS = os.path.join(ROOT, "skills")
WIPE_SECONDS = 60.0  # wall time the fast daemon gets to reach 1.5 s of wiping (~3.3 s simulated)


@pytest.fixture(scope="module")
def wipe_run(tmp_path_factory):
    """(the log of a daemon's wipe_table run, its status while running, wrenches seen on the bus)."""
    logs = tmp_path_factory.mktemp("logs")
    t0 = time.monotonic()
    proc, session = start_daemon(logs, "--fast")
    print(f"daemon up in {time.monotonic() - t0:.1f} s")
    seen = []
    sub = session.declare_subscriber(Keys("panda").wrench("hand"), lambda s: seen.append(s.payload.to_bytes()))
    try:
        r = call(session, "panda", "load", {"path": os.path.join(SKILLS, "wipe_table.yaml"), "start": True}, timeout=60.0)
        assert r["state"] == "running", r
        running = call(session, "panda", "status", timeout=5.0)
        print(f"running after {time.monotonic() - t0:.1f} s")
        # bounded: until the hand has wiped for 1.5 s of simulated time (the skill's whole run
        # is ~10 s; the wipe phase is what the log must show)
        deadline, wipe_t0 = time.monotonic() + WIPE_SECONDS, None
        while True:
            s = call(session, "panda", "status", timeout=5.0)
            assert s["state"] == "running" and not s["fault"], s
            if s["label"] == "wipe" and wipe_t0 is None:
                wipe_t0 = s["t"]
            if wipe_t0 is not None and s["t"] - wipe_t0 > 1.5:
                break
            assert time.monotonic() < deadline, f"no 1.5 s of wiping within {WIPE_SECONDS} s: {s}"
            time.sleep(0.1)
        log = s["log"]
        print(f"wiped after {time.monotonic() - t0:.1f} s")
        call(session, "panda", "stop", timeout=10.0)
    finally:
        sub.undeclare()
        session.close()
        stop(proc)
    return log, running, seen


def test_wipe_table_log_holds_objects_and_wrench(wipe_run):
    log, running, seen = wipe_run
    assert running["world"] == {"objects": ["table", "sponge"], "sensors": ["hand"]}, running["world"]
    topics = {}
    for m in read_messages(log):
        topics.setdefault(m.topic, []).append(m)
    wrench = topics["motorik/panda/wrench/hand"]
    assert len(wrench) > 1000
    # the table pushes back while wiping (the wipe presses 10 N), not while approaching: the
    # state records' modes say when, matched to the wrench samples by log time
    modes = {m.log_time: json.loads(m.data).get("mode") for m in topics["motorik/panda/state"]}
    fz = {mode: [] for mode in ("approach", "wipe")}
    for m in wrench:
        mode = modes.get(m.log_time)
        if mode in fz:
            fz[mode].append(json.loads(m.data)["wrench"]["force"]["z"])
    assert len(fz["wipe"]) > 1000 and len(fz["approach"]) > 1000, {k: len(v) for k, v in fz.items()}
    assert np.median(np.abs(fz["wipe"])) > 5.0, np.median(np.abs(fz["wipe"]))
    assert np.median(np.abs(fz["approach"])) < 1.0, np.median(np.abs(fz["approach"]))
    frames = set()
    for m in topics["motorik/panda/tf"]:
        for tr in json.loads(m.data)["transforms"]:
            frames.add(tr["child_frame_id"])
    assert {"table", "sponge"} <= frames, sorted(frames)
    assert topics.get("motorik/panda/scene"), "no scene update in the log"
    # the wrench also went out live, on the bus
    assert len(seen) > 100
    assert set(json.loads(seen[-1])["wrench"]) == {"force", "torque"}


def test_wipe_table_daemon_log_resimulates_identically(wipe_run):
    report = resimulate(wipe_run[0])
    assert report.records > 3000  # the whole run: ~1.5 s approach, the touch, 1.5 s wiping
    assert report.max_diff == 0.0 and report.label_mismatches == 0, report.line()


# -- in process: swaps between worlds -------------------------------------------------------

def _ticker(d, records):
    robot = d.robot
    lo, hi = np.asarray(robot.model.q_lower), np.asarray(robot.model.q_upper)
    qd_max, tau_max = np.asarray(robot.model.qd_max), np.asarray(robot.model.tau_max)

    def tick(n=1):
        for _ in range(n):
            r = d.runtime.tick()
            d._between()
            records.append(r)
            assert np.all(r.q >= lo - 1e-9) and np.all(r.q <= hi + 1e-9), (r.t, r.q)
            assert np.all(np.abs(r.qd) <= qd_max + 1e-9), (r.t, r.qd)
            assert np.all(np.abs(r.u) <= tau_max + 1e-9), (r.t, r.u)
            assert not r.fault, (r.t, r.fault)
    return tick


def _from_client(d, tick, verb, body):
    box = {}

    def call_():
        try:
            box["r"] = d.handle(verb, body)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test's thread
            box["e"] = exc

    t = threading.Thread(target=call_)
    t.start()
    while t.is_alive():  # no tick while the command is checked and built: it acts at the next safe point
        if d._actions.empty():
            time.sleep(1e-3)
        else:
            tick()
    t.join()
    if "e" in box:
        raise box["e"]
    return box["r"]


@pytest.fixture
def local_daemon(tmp_path):
    session = open_session(listen=endpoint(free_port()))
    d = Daemon(load_robot("panda"), session, skill_dirs=[SKILLS, str(tmp_path)], log_dir=str(tmp_path / "logs"),
               config=RuntimeConfig(realtime=False))
    try:
        yield d
    finally:
        d.close()
        session.close()


def test_swap_reach_wipe_reach_carries_the_robot_within_limits(local_daemon):
    d = local_daemon
    records = []
    tick = _ticker(d, records)
    tick(20)
    alone = d.runtime
    _from_client(d, tick, "load", {"path": "reach.yaml", "start": True})
    tick(150)  # reach is under way: the hand still above the table's top
    before = d.runtime.sim.state()
    r = _from_client(d, tick, "load", {"path": "wipe_table.yaml", "start": True})
    assert r["state"] == "running" and d.runtime is not alone
    assert d.status()["world"]["objects"] == ["table", "sponge"]
    wipe_log = d.log_path
    # carried over: the robot moves on from where it was, with its velocity (a few ticks later)
    q, qd = d.runtime.sim.state()
    assert np.abs(q - before[0]).max() < 0.05 and np.abs(qd).max() > 1e-3
    tick(1500)  # approach and touch
    r = _from_client(d, tick, "load", {"path": "reach.yaml", "start": True})
    assert r["state"] == "running" and d.runtime is alone and d.status()["world"]["objects"] == []
    t_swap = d.runtime.sim.t
    reach_log = d.log_path
    tick(4000)
    assert str(d.state) == "done"
    _from_client(d, tick, "stop", {})
    for closer in d._closers:
        closer.join()
    # both runs started from a moving robot carried over from another world, and re-simulate exactly
    for log in (wipe_log, reach_log):
        report = resimulate(log)
        assert report.records > 1000 and report.max_diff == 0.0 and not report.label_mismatches, (log, report.line())
    # simulated time ran on across both swaps, one period per tick
    t = np.array([r.t for r in records])
    assert np.allclose(np.diff(t), d.runtime.config.dt, atol=1e-9)
    assert t[-1] > t_swap


def test_start_into_a_world_through_the_robot_is_refused(local_daemon):
    d = local_daemon
    tick = _ticker(d, [])
    _from_client(d, tick, "load", {"path": "reach.yaml", "start": True})
    for _ in range(80):  # reach done: the hand at z = 0.4 m, below wipe_table's table top (0.45 m)
        tick(100)
        if str(d.state) == "done":
            break
    assert str(d.state) == "done"
    alone = d.runtime
    with pytest.raises(MotorikError) as err:
        _from_client(d, tick, "load", {"path": "wipe_table.yaml", "start": True})
    assert "'table'" in str(err.value) and "interpenetrate" in str(err.value), err.value
    assert d.runtime is alone and str(d.state) == "done"  # nothing changed: the robot idles where it stood
    tick(10)


HOSTILE_HEAD = "skill: hostile\nrobot: panda\nprimitives:\n  p: {joints: [0], discrete: {goal: [0.1], duration: 0.2}}\n" \
               "automaton:\n  modes:\n    p: {active: [p], final: true}\n"


def test_hostile_scenes_get_located_errors(local_daemon, tmp_path):
    d = local_daemon
    tick = _ticker(d, [])
    many = HOSTILE_HEAD + "scene:\n  objects:\n" + "".join(
        f"    b{i}: {{shape: box, size: [0.01, 0.01, 0.01], position: [{2 + i}, 0, 0], fixed: true}}\n" for i in range(65))
    with pytest.raises(MotorikError) as err:
        _from_client(d, tick, "load", {"yaml": many})
    assert "SCENE_OBJECTS" in str(err.value) and ":10:5:" in str(err.value), err.value
    (tmp_path / "thing.urdf").write_text("<robot name='thing'><link name='a'/></robot>")
    urdf = HOSTILE_HEAD + "scene:\n  objects:\n    thing: {file: thing.urdf, position: [2, 0, 0]}\n"
    (tmp_path / "urdf_skill.yaml").write_text(urdf)
    with pytest.raises(MotorikError) as err:
        _from_client(d, tick, "load", {"path": str(tmp_path / "urdf_skill.yaml")})
    assert "thing" in str(err.value) and "urdf" in str(err.value) and "urdf_skill.yaml:10" in str(err.value), err.value
    outside = HOSTILE_HEAD + "scene:\n  objects:\n    m: {file: /etc/hostname.stl, position: [2, 0, 0], fixed: true}\n"
    with pytest.raises(MotorikError) as err:
        _from_client(d, tick, "load", {"yaml": outside})
    assert "/etc/hostname.stl" in str(err.value), err.value
    assert _from_client(d, tick, "status", {})["state"] == "idle"


def test_a_world_out_of_use_is_freed_by_reference_counting():
    """The daemon freezes what it builds (gc_guard): a world it drops must not need the collector."""
    import gc
    import weakref

    from motorik.runtime.learning.world_runtime import WorldRuntime
    from motorik.tasks import load_skill

    skill = load_skill(os.path.join(SKILLS, "wipe_table.yaml"))
    rt = WorldRuntime(skill, load_robot("panda"), load=False, on_record=lambda r: None)
    rt.load(skill, rt.prepare(skill))
    rt.tick()
    ref = weakref.ref(rt)
    was = gc.isenabled()
    gc.disable()
    try:
        rt.release()
        del rt
        assert ref() is None
    finally:
        if was:
            gc.enable()


def test_reload_keeps_the_world_of_the_same_scene_and_restarts_in_another(local_daemon):
    d = local_daemon
    tick = _ticker(d, [])
    source = open(os.path.join(SKILLS, "wipe_table.yaml")).read()
    _from_client(d, tick, "load", {"path": "wipe_table.yaml", "start": True})
    tick(100)
    world, log = d.runtime, d.log_path
    # a new version, same scene: a hot reload in the world it runs in, the same log
    r = _from_client(d, tick, "load", {"yaml": source.replace("above: [0.45, 0.0, 0.58]", "above: [0.46, 0.0, 0.58]")})
    assert r["reloaded"] is True and d.runtime is world and d.log_path == log, r
    tick(100)
    # another scene (the table 1 cm lower): a start in a new world from the moving robot, a new log
    r = _from_client(d, tick, "load", {"yaml": source.replace("position: [0.5, 0.0, 0.425]", "position: [0.5, 0.0, 0.415]")})
    assert r["reloaded"] is False and "started" in r["did"] and r["state"] == "running", r
    assert d.runtime is not world and d.log_path != log
    assert np.abs(d.runtime.sim.state()[1]).max() > 1e-3  # carried over moving
    tick(100)
