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
