"""The I/O process of a fast run (backpressure): it polls an empty ring every
``writer.FAST_IDLE_SLEEP`` instead of every 0.2 ms (fewer wake-ups, larger batches), and a ring
that fills while it sleeps makes the next poll the short one: a fast run through a small ring
still logs every record, in order, none twice."""
from __future__ import annotations

import os

import pytest

from motorik.robots import load_robot
from motorik.runtime.io.log.mcap_log import is_complete, read_messages
from motorik.runtime.io.ring import writer_main
from motorik.runtime.io.ring.writer import FAST_IDLE_SLEEP, WriterProcess
from motorik.runtime.loop.config import RuntimeConfig
from motorik.runtime.loop.tick import Runtime
from motorik.tasks import load_skill

SKILLS = os.path.join(os.path.dirname(__file__), "..", "skills")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_only_a_fast_run_sleeps_long_between_polls():
    fast = WriterProcess("panda", zenoh=None, backpressure=5.0)
    paced = WriterProcess("panda", zenoh=None)
    try:
        assert fast._base_cfg["idle_sleep"] == FAST_IDLE_SLEEP > writer_main.IDLE_SLEEP
        assert paced._base_cfg["idle_sleep"] is None  # real time keeps the 0.2 ms poll (the state's latency)
    finally:
        fast.close()
        paced.close()


def test_a_fast_run_through_a_small_ring_logs_every_record_once(panda, tmp_path):
    # 16 KiB hold ~25 records: the ring fills many times while the I/O process sleeps
    skill = load_skill(os.path.join(SKILLS, "reach.yaml"))
    io = WriterProcess("panda", urdf_xml=panda.source.xml, zenoh=None, capacity=16 * 1024, backpressure=5.0)
    try:
        log = tmp_path / "fast.mcap"
        io.open_log(log, {"skill_source": "x"})
        rt = Runtime(skill, panda, config=RuntimeConfig(realtime=False), on_record=io.record, on_event=io.event)
        n = rt.run(0.8, until_done=False)
        result = io.close_log()
        assert (result["records"], io.dropped_records, io.stalls) == (n, 0, 0)
    finally:
        io.close()
    assert is_complete(log)
    t = [m.log_time for m in read_messages(log, topics=["motorik/panda/state"])]
    assert len(t) == n == 800 and t == sorted(set(t))
