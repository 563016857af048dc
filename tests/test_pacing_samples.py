"""The loop's pacing samples: a fixed-size ring that keeps the newest samples, oldest first."""
import numpy as np

from motorik.runtime.loop.pacing import RealtimeStats, SampleRing


def test_the_ring_keeps_the_newest_samples_in_order():
    ring = SampleRing(5)
    assert len(ring) == 0 and np.asarray(ring).shape == (0,)
    for x in range(3):
        ring.append(float(x))
    np.testing.assert_array_equal(np.asarray(ring), [0.0, 1.0, 2.0])
    nbytes = ring._buf.nbytes
    for x in range(3, 13):
        ring.append(float(x))
    assert len(ring) == 5 and ring._buf.nbytes == nbytes  # never grows
    np.testing.assert_array_equal(np.asarray(ring), [8.0, 9.0, 10.0, 11.0, 12.0])
    ring.append(13.0)  # the wrap point moves on
    np.testing.assert_array_equal(np.asarray(ring), [9.0, 10.0, 11.0, 12.0, 13.0])


def test_stats_percentiles_read_the_ring():
    st = RealtimeStats(lateness=SampleRing(100), compute=SampleRing(100))
    assert st.p99_jitter() == 0.0 and st.compute_percentiles(50, 99) == (0.0, 0.0)
    for x in np.linspace(0.0, 1.0, 250):  # only the last 100 remain: 0.6 .. 1.0
        st.lateness.append(x)
        st.compute.append(x)
    p50, = st.compute_percentiles(50)
    np.testing.assert_allclose(p50, np.median(np.linspace(0.0, 1.0, 250)[-100:]), rtol=0, atol=1e-12)  # values in [0, 1]
    np.testing.assert_allclose(st.p99_jitter(), np.percentile(np.linspace(0.0, 1.0, 250)[-100:], 99), rtol=0, atol=1e-12)


def test_a_pacer_reserves_the_rings_before_its_first_tick_and_fast_runs_never_do():
    """The rings' 2 x 4.8 MB are allocated and touched when a paced loop begins (so the loop
    never grows), and not at all for a runtime that only runs fast (a learning rollout)."""
    from motorik.runtime.loop.pacing import Pacer

    st = RealtimeStats(lateness=SampleRing(100), compute=SampleRing(100))
    assert st.lateness._buf is None and st.compute._buf is None and np.asarray(st.lateness).shape == (0,)
    Pacer(1e-3, st)
    buf = st.lateness._buf
    assert buf is not None and buf.nbytes == 800 and st.compute._buf.nbytes == 800
    for k in range(150):
        st.lateness.append(float(k))
    assert st.lateness._buf is buf  # the reserved buffer, never another
    np.testing.assert_array_equal(np.asarray(st.lateness), np.arange(50.0, 150.0))


def test_a_fast_runtime_holds_no_pacing_samples():
    from motorik.robots import load_robot
    from motorik.runtime.loop.tick import Runtime
    from motorik.tasks import load_skill

    import os

    rt = Runtime(load_skill(os.path.join(os.path.dirname(__file__), "..", "skills", "reach.yaml")), load_robot("panda"))
    rt.run(0.05, until_done=False)
    assert rt.realtime.lateness._buf is None and rt.realtime.compute._buf is None
    assert rt.realtime.p99_jitter() == 0.0


def test_a_ring_needs_room_for_one_sample():
    import pytest

    with pytest.raises(ValueError, match="capacity must be at least 1"):
        SampleRing(0)
