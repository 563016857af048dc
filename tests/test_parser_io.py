"""Demonstration readers (CSV, NPZ, MCAP) and the bad inputs of issue 7."""
from __future__ import annotations

import json

import numpy as np
import pytest

from motorik.primitives import PrimitiveError
from motorik.primitives.demo_io import Demonstration, read_csv, read_demonstration, read_npz
from motorik.primitives.segmentation import segment


def _write(path, text):
    path.write_text(text)
    return path


def _csv(tmp_path, rows, header="t,a,b"):
    return _write(tmp_path / "d.csv", header + "\n" + "\n".join(rows) + "\n")


def _good_rows(n=50):
    return [f"{i * 0.01:.2f},{np.sin(i * 0.1):.5f},{np.cos(i * 0.1):.5f}" for i in range(n)]


def test_csv_round_trip(tmp_path):
    p = _csv(tmp_path, _good_rows())
    d = read_csv(p)
    assert d.names == ("a", "b")
    assert d.y.shape == (50, 2) and d.t.shape == (50,)
    np.testing.assert_allclose(d.y[:, 0], np.round(np.sin(np.arange(50) * 0.1), 5))
    assert d.notes == []
    # channel selection reorders
    d2 = read_csv(p, channels=["b", "a"])
    np.testing.assert_array_equal(d2.y, d.y[:, ::-1])


def test_csv_missing_column_names_the_column(tmp_path):
    p = _csv(tmp_path, _good_rows())
    with pytest.raises(PrimitiveError, match=r"d\.csv:1: missing column\(s\) 'elbow'"):
        read_csv(p, channels=["a", "elbow"])


def test_csv_short_row_names_line(tmp_path):
    rows = _good_rows()
    rows[6] = "0.06,0.5"
    p = _csv(tmp_path, rows)
    with pytest.raises(PrimitiveError, match=r"d\.csv:8: 2 cell\(s\); expected 3 .*column 'b' is missing"):
        read_csv(p)


def test_csv_bad_cell_names_line_and_column(tmp_path):
    rows = _good_rows()
    rows[3] = "0.03,0.1,abc"
    p = _csv(tmp_path, rows)
    with pytest.raises(PrimitiveError, match=r"d\.csv:5:3: column 'b': 'abc' is not a number"):
        read_csv(p)


def test_csv_header_must_start_with_t(tmp_path):
    p = _csv(tmp_path, _good_rows(), header="time,a,b")
    with pytest.raises(PrimitiveError, match=r"d\.csv:1:1: first header cell is 'time'; expected 't'"):
        read_csv(p)


def test_csv_nan_run_is_refused_with_its_lines(tmp_path):
    rows = _good_rows()
    for i in range(10, 15):
        rows[i] = f"{i * 0.01:.2f},nan,0.1"
    p = _csv(tmp_path, rows)
    with pytest.raises(PrimitiveError, match=r"d\.csv: 12\.\.16: column 'a' has a run of 5 missing value"):
        read_csv(p)
    # a run of at most max_gap samples is interpolated, and said so
    d = read_csv(p, max_gap=5)
    assert np.isfinite(d.y).all()
    assert "interpolated" in d.notes[0]
    np.testing.assert_allclose(d.y[12, 0], np.interp(0.12, [0.09, 0.15], [d.y[9, 0], d.y[15, 0]]))
    with pytest.raises(PrimitiveError, match="max_gap=4"):
        read_csv(p, max_gap=4)


def test_csv_nan_at_the_end_cannot_be_interpolated(tmp_path):
    rows = _good_rows()
    rows[-1] = "0.49,,0.1"
    with pytest.raises(PrimitiveError, match=r"d\.csv: 51\.\.51: column 'a' .* at the end"):
        read_csv(_csv(tmp_path, rows), max_gap=3)


def test_csv_non_monotonic_time_names_line(tmp_path):
    rows = _good_rows()
    rows[20] = "0.15,0.1,0.2"
    with pytest.raises(PrimitiveError, match=r"d\.csv:22:1: time 0\.15 after 0\.19 .*strictly increasing"):
        read_csv(_csv(tmp_path, rows))


def test_csv_single_sample_and_header_only(tmp_path):
    with pytest.raises(PrimitiveError, match="single sample"):
        read_csv(_csv(tmp_path, ["0.0,1.0,2.0"]))
    with pytest.raises(PrimitiveError, match="header only"):
        read_csv(_write(tmp_path / "h.csv", "t,a\n"))
    with pytest.raises(PrimitiveError, match="empty file"):
        read_csv(_write(tmp_path / "e.csv", ""))


def test_npz_reader_and_errors(tmp_path):
    t = np.linspace(0, 1, 30)
    y = np.c_[t, t**2]
    np.savez(tmp_path / "d.npz", t=t, y=y, names=np.array(["x", "z"]))
    d = read_demonstration(tmp_path / "d.npz")
    assert d.names == ("x", "z")
    np.testing.assert_array_equal(d.y, y)
    np.savez(tmp_path / "noy.npz", t=t)
    with pytest.raises(PrimitiveError, match=r"no array 'y'"):
        read_npz(tmp_path / "noy.npz")
    np.savez(tmp_path / "short.npz", t=t, y=y[:-1])
    with pytest.raises(PrimitiveError, match=r"y must have shape \(T, n\) with T = len\(t\) = 30"):
        read_npz(tmp_path / "short.npz")
    yb = y.copy()
    yb[3:9, 1] = np.nan
    np.savez(tmp_path / "nan.npz", t=t, y=yb)
    with pytest.raises(PrimitiveError, match=r"sample 3\.\.sample 8: column 'y1' has a run of 6"):
        read_npz(tmp_path / "nan.npz")
    with pytest.raises(PrimitiveError, match="unknown demonstration format '.txt'"):
        read_demonstration(tmp_path / "d.txt")


def test_demonstration_validates_in_memory():
    t = np.linspace(0, 1, 20)
    with pytest.raises(PrimitiveError, match="not strictly increasing at sample 5"):
        Demonstration(np.r_[t[:5], t[3], t[6:]], np.zeros((20, 1)), ("a",))
    y = np.zeros((20, 1))
    y[7] = np.nan
    with pytest.raises(PrimitiveError, match=r"channel 'a' has 1 non-finite value\(s\), first run at samples 7\.\.7"):
        Demonstration(t, y, ("a",))
    with pytest.raises(PrimitiveError, match="at least 2"):
        Demonstration(t[:1], y[:1], ("a",))


def test_flat_signal_gives_empty_segmentation_with_reason():
    rng = np.random.default_rng(0)
    t = np.arange(0, 3, 0.005)
    y = 0.3 + rng.normal(0, 1e-3, (t.size, 2))  # sensor noise around a still posture
    seg = segment(t, y)
    assert seg.segments == [] and seg.boundaries == []
    assert seg.reason is not None and "flat signal" in seg.reason
    # exactly constant too (noise estimate 0)
    assert "flat" in segment(t, np.ones((t.size, 1))).reason


def test_segment_rejects_too_few_samples():
    with pytest.raises(PrimitiveError, match="need at least 10"):
        segment(np.arange(5) * 0.01, np.arange(5.0))


def test_mcap_state_channel_is_a_demonstration(tmp_path):
    """A real MCAP log written by motorik's logger; joint names from the robot in its metadata."""
    from motorik.runtime.io.log.demo_mcap import read_mcap_demonstration
    from motorik.runtime.io.log.mcap_log import McapLogger
    from motorik.runtime.io.wire.schemas import StateEncoder

    enc = StateEncoder()
    path = tmp_path / "run.mcap"
    t = np.arange(0, 1.0, 0.01)
    q = np.c_[np.sin(t), np.cos(t)]
    with McapLogger(path, robot="planar2") as log:
        for ti, qi in zip(t, q):
            log.log_state(enc.encode(ti, "m", [], qi, 0 * qi, 0 * qi, {}, None, 0, 0), ti)
    d = read_mcap_demonstration(path)
    np.testing.assert_allclose(d.t, t)
    np.testing.assert_allclose(d.y, q)
    assert d.names == ("joint1", "joint2")


def test_mcap_reader_errors(tmp_path):
    from motorik.runtime.io.log.demo_mcap import read_mcap_demonstration
    from motorik.runtime.io.log.mcap_log import McapLogger
    from motorik.runtime.io.wire.schemas import WireError

    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap")
    with pytest.raises(WireError, match="not an MCAP file"):
        read_mcap_demonstration(bad)
    empty = tmp_path / "empty.mcap"
    with McapLogger(empty, robot="planar2"):
        pass
    with pytest.raises(WireError, match="no state records"):
        read_mcap_demonstration(empty)
    # a log whose time goes backwards (two runs appended) is no demonstration
    back = tmp_path / "back.mcap"
    with McapLogger(back, robot="planar2") as log:
        ch = log.state_channel
        for k, ti in enumerate([0.0, 0.01, 0.02, 0.01, 0.03]):
            rec = {"t": ti, "mode": None, "active": [], "q": [k, 0], "qd": [0, 0], "u": [0, 0], "errors": {},
                   "damping": None, "clamped": 0, "overruns": 0}
            log.write(ch, json.dumps(rec).encode(), log.log_time(0.01 * k))
    with pytest.raises(PrimitiveError, match="not strictly increasing at sample 3"):
        read_mcap_demonstration(back)


JOINT_STATE_MSGDEF = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def _ros2_joint_states(path, t, q, names, t0_ns=1_700_000_000_000_000_000, extra_topic=True):
    """A real ROS 2 MCAP (CDR, ros2msg schemas) written by mcap-ros2-support's writer."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        if extra_topic:
            st = w.register_msgdef("std_msgs/msg/String", "string data\n")
        for k, (ti, qi) in enumerate(zip(t, q)):
            ns = t0_ns + int(round(ti * 1e9))
            stamp = {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}
            w.write_message("/joint_states", js, {"header": {"stamp": stamp, "frame_id": ""}, "name": list(names),
                                                  "position": [float(v) for v in qi], "velocity": [], "effort": []},
                            log_time=ns + 2_000_000, publish_time=ns)  # logged 2 ms after the stamp
            if extra_topic and k % 50 == 0:
                w.write_message("/chatter", st, {"data": "hello"}, log_time=ns, publish_time=ns)
        w.finish()


def test_ros2_joint_state_mcap_is_a_demonstration(tmp_path):
    """sensor_msgs/JointState in CDR (a ROS 2 bag): positions, joint names from the messages,
    time from the log time or the header stamp; then segmented like any demonstration."""
    from lab.fixtures.handwriting import lasa_stroke, stroke_sequence
    from motorik.runtime.io.log.demo_mcap import read_mcap_demonstration

    strokes = [lasa_stroke(n, 1, scale=0.008) for n in ("Angle", "Sshape")]
    d = stroke_sequence(strokes, join="rest", rest=(0.5, 0.5), seed=1)
    path = tmp_path / "bag.mcap"
    _ros2_joint_states(path, d.t, d.y, ("shoulder", "elbow"))
    demo = read_mcap_demonstration(path, topic="/joint_states")
    assert demo.names == ("shoulder", "elbow")
    np.testing.assert_allclose(demo.y, d.y)
    np.testing.assert_allclose(demo.t, d.t - d.t[0], atol=2e-9)
    by_stamp = read_mcap_demonstration(path, topic="/joint_states", field="position", time_field="header.stamp")
    np.testing.assert_allclose(by_stamp.t, demo.t, atol=2e-9)
    one = read_mcap_demonstration(path, topic="/joint_states", field="position[1]")
    assert one.names == ("position[1]",) and np.array_equal(one.y[:, 0], demo.y[:, 1])
    seg = segment(demo.t, demo.y)
    assert [b.cause for b in seg.boundaries] == ["rest"] and abs(seg.boundaries[0].t - d.boundaries[0]) < 0.3


def test_json_mcap_topic_by_field_path(tmp_path):
    """A foreign MCAP with JSON messages: positions by comma-separated field paths."""
    from mcap.writer import Writer

    from motorik.runtime.io.log.demo_mcap import read_mcap_demonstration

    path = tmp_path / "poses.mcap"
    t = np.arange(0, 2, 0.01)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("Pose", "jsonschema", b"{}")
        cid = w.register_channel("/hand/pose", "json", sid)
        for ti in t:
            msg = {"stamp": float(ti), "pose": {"position": {"x": np.sin(ti), "y": np.cos(ti), "z": 0.5}}}
            w.add_message(cid, log_time=int(ti * 1e9), data=json.dumps(msg).encode(), publish_time=int(ti * 1e9))
        w.finish()
    d = read_mcap_demonstration(path, topic="/hand/pose", field="pose.position.x, pose.position.y", time_field="stamp")
    assert d.names == ("pose.position.x", "pose.position.y")
    np.testing.assert_allclose(d.y, np.c_[np.sin(t), np.cos(t)])
    np.testing.assert_allclose(d.t, t)


def test_foreign_mcap_errors_name_topic_message_and_field(tmp_path):
    from motorik.runtime.io.log.demo_mcap import read_mcap_demonstration
    from motorik.runtime.io.errors import WireError

    t = np.arange(0, 1, 0.01)
    path = tmp_path / "bag.mcap"
    _ros2_joint_states(path, t, np.c_[t, t], ("a", "b"))
    with pytest.raises(WireError, match=r"no state records.*its topics are /chatter, /joint_states: pass topic= and field="):
        read_mcap_demonstration(path)
    with pytest.raises(WireError, match=r"no messages on topic /nope; its topics are /chatter, /joint_states"):
        read_mcap_demonstration(path, topic="/nope", field="x")
    with pytest.raises(WireError, match=r"message 0 on /joint_states: field 'positon': no field 'positon' \(it has .*position"):
        read_mcap_demonstration(path, topic="/joint_states", field="positon")
    with pytest.raises(WireError, match=r"message 0 on /joint_states: field 'name'.*'a' is not a number"):
        read_mcap_demonstration(path, topic="/joint_states", field="name")
    with pytest.raises(WireError, match=r"carries 'std_msgs/msg/String' messages; pass field="):
        read_mcap_demonstration(path, topic="/chatter")
    with pytest.raises(WireError, match=r"field 'position\[x\]': index \[x\] is not an integer"):
        read_mcap_demonstration(path, topic="/joint_states", field="position[x]")
