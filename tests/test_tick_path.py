"""The Python around the compiled tick (issue 21): the plant's step path, fast mode that does only
what was asked, the world's readouts (object poses, the sensor wrench) in the record and the log."""
from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest

from motorik.robots import RobotError, load_robot
from motorik.runtime.io.local import LocalIO
from motorik.runtime.io.log.mcap_log import McapLogger, read_messages
from motorik.runtime.io.scene_view import SceneSink
from motorik.runtime.io.wire.schemas import WRENCH
from motorik.runtime.io.ring.writer import WriterProcess
from motorik.runtime.control.scene_binding import robot_scene
from motorik.runtime.learning.world_runtime import WorldRuntime, WorldTickRecord
from motorik.runtime.loop.active_skill import ActiveSkill
from motorik.runtime.loop.config import RuntimeConfig
from motorik.runtime.loop.tick import Runtime
from motorik.runtime.service.run_session import run_skill_file
from motorik.tasks import load_skill

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
SKILLS = os.path.join(ROOT, "skills")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


# -- the plant's step path -----------------------------------------------------------------
def test_step_reuses_its_clamp_mask_and_clamps_to_a_changed_limit(panda):
    sim = panda.simulation(1e-3)
    q0 = panda.model.q_rest.copy()
    sim.set_state(q0)
    g = panda.model.gravity(q0)
    first = sim.step(g)
    assert not first.any()
    sim.tau_max = np.full(7, 1.0)  # the lower bound follows the upper one
    u = np.array([5.0, -5.0, 0.5, -0.5, 1.0, -1.0, 0.0])
    second = sim.step(u)
    assert second is first  # one preallocated mask: the step allocates none
    assert second.tolist() == [True, True, False, False, False, False, False]
    assert sim.clamp_count == 1


def test_step_refuses_a_non_finite_command_once_and_changes_nothing(panda):
    sim = panda.simulation(1e-3)
    sim.set_state(panda.model.q_rest)
    q_before, qd_before = sim.state()
    t_before = sim.t
    for bad in (np.nan, np.inf):
        u = np.zeros(7)
        u[3] = bad
        with pytest.raises(RobotError, match="NaN or inf"):
            sim.step(u)
    q, qd = sim.state()
    assert sim.t == t_before and np.array_equal(q, q_before) and np.array_equal(qd, qd_before)


def test_state_hands_out_arrays_that_the_next_step_does_not_change(panda):
    sim = panda.simulation(1e-3)
    sim.set_state(panda.model.q_rest)
    q1, qd1 = sim.state()
    keep_q, keep_qd = q1.copy(), qd1.copy()
    for _ in range(20):
        sim.step(np.zeros(7))  # falls under gravity: the state moves
    q2, qd2 = sim.state()
    assert np.abs(qd2).max() > 1e-3
    assert np.array_equal(q1, keep_q) and np.array_equal(qd1, keep_qd)  # a record keeps what it got
    before = q2[0]
    q2[0] += 1.0
    assert sim.state()[0][0] == before  # and its array is not the world's


def test_a_nan_command_still_ends_in_the_safe_hold(panda):
    rt = Runtime(load_skill(os.path.join(SKILLS, "reach.yaml")), panda, config=RuntimeConfig(realtime=False))
    rt.tick()
    t = rt.sim.t
    rt._control = lambda t, q, qd: (np.full(7, np.nan), (), (), 0.0, ())  # a solve that yields NaN
    r = rt.tick()
    assert rt.fault.startswith("non-finite torque") and r.label == "safe_hold"
    assert np.isfinite(r.u).all() and np.all(np.abs(r.u) <= panda.model.tau_max)
    assert rt.sim.t == pytest.approx(t + 1e-3, abs=1e-12)  # the plant stepped once, with the hold


# -- fast mode does only what was asked ----------------------------------------------------
class _Counting:
    """Counts the state encodings of a sink (the encoder itself still runs)."""

    def __init__(self, enc):
        self.enc, self.n = enc, 0

    def encode(self, *a, **kw):
        self.n += 1
        return self.enc.encode(*a, **kw)


def test_nothing_published_or_logged_encodes_nothing(panda, tmp_path):
    skill = load_skill(os.path.join(SKILLS, "reach.yaml"))
    idle = LocalIO(panda.model, robot="panda", frames=["panda_hand"])
    idle.sink._enc = counting = _Counting(idle.sink._enc)
    rt = Runtime(skill, panda, config=RuntimeConfig(realtime=False), on_record=idle.record, on_event=idle.event)
    rt.run(0.2, until_done=False)
    assert idle.records == 200 and counting.n == 0
    idle.close()
    # the same sink with a log encodes every record: the count above could have been 200
    logged = LocalIO(panda.model, robot="panda", frames=["panda_hand"])
    logged.sink._enc = counting = _Counting(logged.sink._enc)
    logged.open_log(tmp_path / "x.mcap", {"skill_source": "x"})
    rt = Runtime(skill, panda, config=RuntimeConfig(realtime=False), on_record=logged.record, on_event=logged.event)
    rt.run(0.2, until_done=False)
    logged.close()
    assert counting.n == 200


def test_a_fast_run_through_a_full_ring_waits_for_the_writer_and_logs_every_record(panda, tmp_path):
    skill = load_skill(os.path.join(SKILLS, "reach.yaml"))
    logged = {}
    for wait in (0.0, 5.0):
        io = WriterProcess("panda", urdf_xml=panda.source.xml, zenoh=None, capacity=4096, backpressure=wait)
        try:
            io.open_log(tmp_path / f"wait{wait}.mcap", {"skill_source": "x"})
            rt = Runtime(skill, panda, config=RuntimeConfig(realtime=False), on_record=io.record, on_event=io.event)
            rt.run(0.4, until_done=False)
            result = io.close_log()
            logged[wait] = (result["records"], io.dropped_records)
        finally:
            io.close()
    assert logged[5.0] == (400, 0)
    assert logged[0.0][1] > 0 and logged[0.0][0] + logged[0.0][1] == 400  # 4 KiB without waiting: drops


def test_motorik_run_fast_with_a_log_goes_through_the_io_process(tmp_path):
    log = str(tmp_path / "reach.mcap")
    s = run_skill_file(os.path.join(SKILLS, "reach.yaml"), fast=True, bus=False, log_path=log, duration=0.3)
    assert s.io.get("writer") and s.io["dropped_records"] == 0
    states = [m for m in read_messages(log, topics=["motorik/panda/state"])]
    assert len(states) == s.ticks == 300
    s = run_skill_file(os.path.join(SKILLS, "reach.yaml"), fast=True, bus=False, log_path=None, duration=0.3)
    assert not s.io.get("writer") and s.ticks == 300


# -- the world: readouts as hooks, in the record and the log ------------------------------
def test_a_world_skill_runs_a_plain_active_skill_with_the_readout_hook(panda):
    skill = load_skill(os.path.join(SKILLS, "wipe_table.yaml"))
    rt = WorldRuntime(skill, panda, config=RuntimeConfig(realtime=False))
    assert type(rt._active) is ActiveSkill and rt._active.readout is not None
    rt.swap(skill)
    rt.tick()
    assert type(rt._active) is ActiveSkill and rt._active.readout is not None  # a hot swap keeps the world
    plain = Runtime(load_skill(os.path.join(SKILLS, "reach.yaml")), panda)
    assert plain._active.readout is None


def test_the_log_holds_each_ticks_measured_wrench_and_object_poses(panda, tmp_path):
    skill = load_skill(os.path.join(SKILLS, "wipe_table.yaml"))
    objects, sensors = robot_scene(skill.scene)
    path = tmp_path / "wipe.mcap"
    seen = []
    with McapLogger(path, robot="panda") as log:
        sink = SceneSink(objects, "panda", logger=log, sensors=sensors)

        def on_record(r):
            seen.append((r.t, r.wrenches.copy(), r.objects.copy()))
            sink(r)

        rt = WorldRuntime(skill, panda, config=RuntimeConfig(realtime=False), on_record=on_record)
        for _ in range(150):
            r = rt.tick()
            assert isinstance(r, WorldTickRecord) and r.wrenches.shape == (1, 6)
            np.testing.assert_array_equal(r.wrenches[0], rt.sim.sensors["hand"].wrench)
    msgs = list(read_messages(path, topics=["motorik/panda/wrench/hand"]))
    assert len(msgs) == 150 and {m.schema for m in msgs} == {WRENCH}
    for m, (t, w, _) in zip(msgs, seen):
        d = json.loads(m.data)
        assert d["header"]["frame_id"] == "panda_hand"
        got = [d["wrench"]["force"][k] for k in "xyz"] + [d["wrench"]["torque"][k] for k in "xyz"]
        assert got == w[0].tolist()  # JSON's shortest round-trip floats: exactly the reading
    assert np.abs(np.array([s[1] for s in seen])).max() > 0.0  # the sensor's seeded noise: not all zero
    tf = [json.loads(m.data) for m in read_messages(path, topics=["motorik/panda/tf"])]
    sponge = [x for doc in tf for x in doc["transforms"] if x["child_frame_id"] == "sponge"]
    assert len(sponge) == 15  # every 10th record
    np.testing.assert_allclose([sponge[-1]["translation"][k] for k in "xyz"], seen[140][2][1, :3], atol=0.0)


@pytest.mark.parametrize("fast", [True, False])
def test_motorik_run_logs_wipe_tables_wrench_and_objects_through_the_io_process(tmp_path, fast):
    log = str(tmp_path / "wipe.mcap")
    s = run_skill_file(os.path.join(SKILLS, "wipe_table.yaml"), fast=fast, bus=False, log_path=log, duration=0.2)
    assert s.io.get("writer") and s.io["dropped_records"] == 0  # the ring and the I/O process, as real time
    assert s.ticks == 200
    by_topic: dict = {}
    for m in read_messages(log):
        by_topic.setdefault(m.topic, []).append(m)
    wrench = [json.loads(m.data) for m in by_topic["motorik/panda/wrench/hand"]]
    assert len(wrench) == 200 and {m.schema for m in by_topic["motorik/panda/wrench/hand"]} == {WRENCH}
    assert all(d["header"]["frame_id"] == "panda_hand" for d in wrench)
    assert max(abs(d["wrench"]["force"]["z"]) for d in wrench) > 0.0  # the sensor's noise (0.2 N): a reading
    frames = {x["child_frame_id"] for m in by_topic["motorik/panda/tf"] for x in json.loads(m.data)["transforms"]}
    assert {"table", "sponge", "panda_hand"} <= frames  # the objects beside the robot's links
    assert by_topic["motorik/panda/scene"][0].schema == "foxglove.SceneUpdate"


def test_a_stuck_writer_costs_a_fast_run_one_bounded_wait_not_one_per_tick(panda, tmp_path):
    import signal

    skill = load_skill(os.path.join(SKILLS, "reach.yaml"))
    io = WriterProcess("panda", urdf_xml=panda.source.xml, zenoh=None, capacity=4096, backpressure=0.2)
    try:
        io.open_log(tmp_path / "stuck.mcap", {"skill_source": "x"})
        rt = Runtime(skill, panda, config=RuntimeConfig(realtime=False), on_record=io.record, on_event=io.event)
        os.kill(io.proc.pid, signal.SIGSTOP)  # alive, releasing nothing: the ring fills within a few ticks
        try:
            assert rt.run(0.3, until_done=False) == 300
        finally:
            os.kill(io.proc.pid, signal.SIGCONT)
        assert io.stalls == 1 and io.dropped_records > 0 and io.records + io.dropped_records == 300
        end = time.monotonic() + 20
        while io.ring.used() and time.monotonic() < end:  # the writer runs again and drains the ring
            time.sleep(0.01)
        before = io.records
        rt.run(0.1, until_done=False)
        assert io.records > before and io.records + io.dropped_records == 400  # records pass again
    finally:
        io.close()
