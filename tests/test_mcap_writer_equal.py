"""The log writer's output, message for message: what the I/O process writes for a fixed stream of
ring records (robot, world, events; both profiles) is what the writer wrote before its chunk
builder was replaced (a digest of every message kept in tests/data; in a ros2 bag of a world the
objects' /tf messages are CDR since, see below), and what the ``mcap``
library's own Writer writes for the same records; the file reads back with the stock indexed
reader (summary, chunk and message indexes), our bounded scan, and ``motorik log info``.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from motorik.robots import load_robot
from motorik.runtime.io.log.mcap_log import McapLogger, read_messages
from motorik.runtime.io.ring.record_codec import RecordPacker, RecordUnpacker
from motorik.runtime.io.scene_view import SceneSink
from motorik.runtime.io.sinks import RecordSink
from motorik.runtime.learning.world_runtime import WorldTickRecord
from motorik.runtime.loop.record import TickRecord

GOLDEN = Path(__file__).parent / "data" / "mcap_writer_golden.json"
T0_NS = 1_700_000_000_123_456_789
WALL0 = 1_700_000_000_000_000_000
N = 240  # records: ~5 chunks of 50 ms of log time at dt 1 ms
DT = 1e-3


class _Obj:
    def __init__(self, name, shape, size, color):
        self.name, self.shape, self.size, self.color = name, shape, size, color


class _Sensor:
    def __init__(self, name, link):
        self.name, self.link = name, link


OBJECTS = [_Obj("table", "box", (0.8, 1.2, 0.04), (0.6, 0.4, 0.2)), _Obj("ball", "sphere", (0.05,), (1, 0, 0, 1)),
           _Obj("floor", "plane", (), (0.5, 0.5, 0.5))]
SENSORS = [_Sensor("hand", "panda_hand")]


def _records(world: bool):
    """A fixed stream of tick records (seeded), packed and unpacked as the ring carries them."""
    rng = np.random.default_rng(7)
    packer, out = RecordPacker(), []
    for i in range(N):
        q = rng.normal(size=7)
        fields = (i * DT, "reach" if i < N // 2 else "place", (("reach", np.float64(1 - i / N)), ("keep", 0.5)),
                  q, 0.1 * q, 10 * q, {"reach": np.float64(abs(q[0])), "keep": 0.01}, np.float64(1e-4 * i), i % 3, 0)
        extra = dict(limits=("panda_joint6 velocity upper",) if i % 17 == 0 else ())
        if world:
            r = WorldTickRecord(*fields, **extra, objects=rng.normal(size=(len(OBJECTS), 13)),
                                wrenches=rng.normal(size=(len(SENSORS), 6)))
        else:
            r = TickRecord(*fields, **extra)
        if packer.layout is None:
            packer.bind(r)
        kind, payload = packer.pack(r)
        out.append((kind, payload))
    unpacker = RecordUnpacker(packer.layout)
    return [unpacker.unpack(k, p)._replace(wall_ns=WALL0 + 997_000 * i) for i, (k, p) in enumerate(out)]


def write_log(path: Path, *, profile: str = "motorik", world: bool = False, model=None, frames=(), tf_every: int = 0,
              writer: str | None = None) -> None:
    """The I/O process's handling of `_records` into `path` (writer_main.Writer._handle and drain)."""
    robot = load_robot("panda")
    kw = {} if writer is None else {"writer": writer}
    log = McapLogger(path, robot="panda", t0_ns=T0_NS, record_boundaries=True, profile=profile, urdf=robot.source.xml,
                     metadata={"skill_source": "name: reach\n", "config": {"dt": DT}}, flush_period=3600.0, **kw)
    log._flush_log_ns = 50_000_000  # chunks by log time only (50 ms), never by the wall clock: the same every run
    sink = RecordSink(model, logger=log, tf_every=tf_every, frames=frames)
    scene = SceneSink(OBJECTS, "panda", logger=log, sensors=SENSORS, scene_every=0.1) if world else None
    for i, r in enumerate(_records(world)):
        sink(r)
        if scene is not None:
            scene(r)
        if i % 50 == 7:
            sink.event(r.t, "transition", f"tick {i}: reach -> place")
        log.end_record()
    log.close()


def _messages(path: Path):
    return [(m.topic, m.log_time, m.sequence, m.data) for m in read_messages(path)]


def _digest(msgs) -> list:
    return [[t, lt, seq, hashlib.blake2b(d, digest_size=10).hexdigest()] for t, lt, seq, d in msgs]


CASES = {"motorik": dict(profile="motorik"), "motorik-world": dict(profile="motorik", world=True),
         "ros2": dict(profile="ros2"), "ros2-world": dict(profile="ros2", world=True)}


def golden() -> dict:
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("case", sorted(CASES))
def test_messages_equal_the_writer_of_before(tmp_path, case):
    """Every message (topic, log time, sequence, bytes) as the writer before the lean chunk builder
    wrote it for the same records (digests generated then: ``python tests/test_mcap_writer_equal.py``;
    regenerated once since, for the 24 object /tf messages of ``ros2-world`` alone, when they
    became CDR: every other digest is main's)."""
    path = tmp_path / f"{case}.mcap"
    write_log(path, **CASES[case])
    got = _digest(_messages(path))
    want = golden()[case]
    assert len(got) == len(want)
    for i, (g, w) in enumerate(zip(got, want)):
        assert g == w, f"message {i}: {g} != {w}"


def _file_view(path: Path):
    """Everything of a log but the wall clock: schemas, channels, metadata, attachments, the
    messages, the statistics; from the stock indexed reader (summary, chunk and message indexes)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = sorted((s.id, s.name, s.encoding, s.data) for s in summary.schemas.values())
        channels = sorted((c.id, c.topic, c.message_encoding, c.schema_id, tuple(sorted(c.metadata.items())))
                          for c in summary.channels.values())
        st = summary.statistics
        stats = (st.message_count, st.schema_count, st.channel_count, st.attachment_count, st.metadata_count,
                 st.chunk_count, st.message_start_time, st.message_end_time, dict(st.channel_message_counts))
        metadata = [(m.name, {k: v for k, v in m.metadata.items() if k != "versions"}) for m in reader.iter_metadata()]
        attachments = [(a.name, a.media_type, a.log_time, a.create_time, a.data) for a in reader.iter_attachments()]
        indexed = [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]
        chunks = [(ci.message_start_time, ci.message_end_time, ci.compression, sorted(ci.message_index_offsets))
                  for ci in summary.chunk_indexes]
        indexes = [_message_indexes(f, ci) for ci in summary.chunk_indexes]
    return dict(schemas=schemas, channels=channels, stats=stats, metadata=metadata, attachments=attachments,
                indexed=indexed, chunks=chunks, indexes=indexes)


def _message_indexes(f, ci) -> dict:
    """The chunk's message indexes, each entry checked against the record it points at in the
    decompressed chunk: ``{channel id: [(log time, offset), ...]}``."""
    import struct

    import zstandard

    f.seek(ci.chunk_start_offset)
    head = f.read(9 + 8 * 3 + 4)
    op, _, _, _, usize, _ = struct.unpack("<BQQQQI", head)
    (clen,) = struct.unpack("<I", f.read(4))
    assert op == 0x06 and f.read(clen) == b"zstd"
    (dlen,) = struct.unpack("<Q", f.read(8))
    data = zstandard.ZstdDecompressor().decompress(f.read(dlen), max_output_size=usize)
    out = {}
    for cid, off in ci.message_index_offsets.items():
        f.seek(off)
        op, length, ch, n = struct.unpack("<BQHI", f.read(15))
        assert op == 0x07 and ch == cid and length == 6 + n
        entries = [struct.unpack_from("<QQ", f.read(16)) for _ in range(n // 16)]
        for log_time, pos in entries:  # each entry is its message: opcode, channel, log time
            mop, _, mch, _, mt = struct.unpack_from("<BQHIQ", data, pos)
            assert (mop, mch, mt) == (0x05, cid, log_time)
        out[cid] = entries
    return out


@pytest.mark.parametrize("case", ["motorik-world", "ros2"])
def test_file_equals_the_mcap_writers(tmp_path, case):
    """The same records through the ``mcap`` library's Writer (``writer="mcap"``, the oracle) give
    the same file to every reader: records, summary, chunk boundaries and message indexes; link and
    frame poses (forward kinematics) included."""
    robot = load_robot("panda")
    kw = dict(CASES[case], model=robot.model, frames=[robot.end_effector], tf_every=20)
    (tmp_path / "lean").mkdir()
    (tmp_path / "mcap").mkdir()
    lean_path, ref_path = tmp_path / "lean" / "run.mcap", tmp_path / "mcap" / "run.mcap"  # the name is in the metadata
    write_log(lean_path, **kw)
    write_log(ref_path, writer="mcap", **kw)
    lean, ref = _file_view(lean_path), _file_view(ref_path)
    for key in ref:
        assert lean[key] == ref[key], key
    assert _messages(lean_path) == ref["indexed"]  # file order = log-time order here
    assert len(ref["chunks"]) >= 4


def test_frame_poses_in_the_state_are_forward_kinematics(tmp_path):
    """The state's ``poses`` (the I/O process's forward kinematics, every record) are exactly
    ``schemas.frame_poses`` of Pinocchio's frame placements at the record's q."""
    import pinocchio as pin

    from motorik.runtime.io.wire.schemas import frame_poses

    robot = load_robot("panda")
    ee = robot.end_effector
    path = tmp_path / "run.mcap"
    write_log(path, model=robot.model, frames=[ee, "panda_link4"], tf_every=20)
    m = robot.model.pin_model
    d = m.createData()
    states = [json.loads(x.data) for x in read_messages(path) if x.topic == "motorik/panda/state"]
    assert len(states) == N
    for doc in states:
        pin.framesForwardKinematics(m, d, np.asarray(doc["q"]))
        oMf = [d.oMf[m.getFrameId(f)] for f in (ee, "panda_link4")]
        want = frame_poses([ee, "panda_link4"], [x.translation for x in oMf],
                           [pin.Quaternion(x.rotation).coeffs() for x in oMf])
        assert doc["poses"] == want


def test_a_ros2_bag_of_a_world_has_its_object_frames_as_tf_messages(tmp_path):
    """In profile ``ros2`` the objects' frames on ``/tf`` are ``tf2_msgs/msg/TFMessage`` CDR (the
    writer of before put the bus's FrameTransforms JSON there, on the CDR channel), each object's
    pose that of its record. The golden digests differ from before by exactly these 24 messages."""
    typesys = pytest.importorskip("rosbags.typesys")
    store = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    path = tmp_path / "bag.mcap"
    write_log(path, profile="ros2", world=True)
    tfs = [m for m in read_messages(path) if m.topic == "/tf"]
    assert len(tfs) == N // 10
    records = _records(True)
    for k, m in enumerate(tfs):
        msg = store.deserialize_cdr(m.data, "tf2_msgs/msg/TFMessage")
        r = records[10 * k]
        assert [t.child_frame_id for t in msg.transforms] == [o.name for o in OBJECTS]
        for row, t in zip(np.asarray(r.objects).reshape(-1, 13), msg.transforms):
            assert t.header.frame_id == "world"
            assert t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec == m.log_time
            got = [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
                   t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w]
            assert got == row[:7].tolist()


def test_log_info_reads_it(tmp_path, capsys):
    from motorik.runtime.cli import main as cli

    path = tmp_path / "run.mcap"
    write_log(path, world=True)
    assert cli(["log", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "motorik/panda/state" in out and "motorik/panda/wrench/hand" in out


if __name__ == "__main__":  # regenerate the digests (only with the writer the digests are to hold)
    import sys
    import tempfile

    out = {}
    with tempfile.TemporaryDirectory() as d:
        for case, kw in CASES.items():
            p = Path(d) / f"{case}.mcap"
            write_log(p, **kw)
            out[case] = _digest(_messages(p))
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text("{\n" + ",\n".join(f"{json.dumps(case)}: [\n" + ",\n".join(json.dumps(m) for m in msgs) + "]"
                                           for case, msgs in out.items()) + "\n}\n")
    print(f"{GOLDEN}: {sum(len(v) for v in out.values())} messages", file=sys.stderr)
