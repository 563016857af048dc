"""ROS 2 on the wire and on disk without ROS: CDR messages, their definitions and hashes, rmw_zenoh keys.

motorik can mirror a run for ROS 2 tools: ``sensor_msgs/msg/JointState`` (joint positions,
velocities, torques) and ``tf2_msgs/msg/TFMessage`` (link poses), serialized in CDR
(little endian, the encapsulation ROS 2 uses), published on the key expressions of ROS 2's
Zenoh middleware (rmw_zenoh, per distro: ``DISTROS``) and written into an MCAP log of profile
``ros2`` (schema encoding ``ros2msg``, message encoding ``cdr``) that ``ros2 bag`` and
Foxglove read, like the rosbag2 of one distro (`msgdef`, `channel_metadata`,
`rosbag2_metadata`: the message definitions differ in Humble's ``Log`` constants, ``byte``
there and ``uint8`` from Jazzy on; Humble's rosbag2 writes QoS enums as integers and no type
hash, and records the distro as ``ROS_DISTRO``). Nothing here imports ROS; the tests decode
with ROS 2 message libraries from PyPI (``rosbags``, ``mcap-ros2-support``).

rmw_zenoh conventions, checked against its released sources (Humble 0.1.9, Jazzy 0.2.10,
Kilted 0.6.7, Rolling 0.12.0; ``DISTROS``):

* data key: ``<domain_id>/<topic without its leading '/'>/<DDS type name>/<type hash>``, e.g.
  ``0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e...``; the hash is the
  REP 2011 type-description hash (``RIHS01_`` + SHA-256), so a subscriber of another
  version of the message does not match. Humble has no type hashes: its rmw_zenoh writes
  the literal ``TypeHashNotSupported`` there (``rmw_publisher_data.cpp``), in keys and tokens;
* every sample carries an attachment: sequence number (int64), source timestamp (int64,
  [ns]), source GID (16 bytes), in Zenoh's serialization format (little-endian integers,
  the byte sequence prefixed by its length as a LEB128 varint): the positional form of
  Humble >= 0.1.2, Jazzy >= 0.2.4, every Kilted (0.6.x) and Rolling >= 0.6.0 (earlier
  releases wrote key-value attachments, which this module does not); an entity's GID is the
  XXH3-128 hash of its liveliness key, low 64 bits then high 64 bits, each little endian (``liveliness_utils.cpp``, `entity_gid`);
* discovery (``ros2 topic list``) reads liveliness tokens ``@ros2_lv/<domain>/<zid>/<node
  id>/<entity id>/<kind>/<enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]`` where
  ``/`` inside names is written ``%`` and an empty name is ``%``; the QoS part names only
  what differs from rmw_zenoh's defaults (reliable, volatile, keep last 42, infinite
  deadline, lifespan and lease): ``::,10:,:,:,,`` is keep last 10 (`qos_keyexpr`).
"""
from __future__ import annotations

import struct
from typing import Sequence

import numpy as np
import xxhash

from ..errors import WireError

__all__ = ["JOINT_STATE", "TF_MESSAGE", "STRING", "LOG", "CLOCK", "encode_clock", "QOS_VOLATILE", "QOS_LATCHED",
           "QOS_ROSOUT", "QOS_CLOCK", "qos_profiles_yaml", "TYPE_HASHES", "MSGDEFS", "MSGDEFS_BY_DISTRO", "msgdef",
           "channel_metadata", "rosbag2_metadata", "ROSBAG2_METADATA", "dds_type", "data_key",
           "attachment", "JointStateEncoder", "encode_tf_message", "encode_string", "encode_log",
           "node_token", "publisher_token", "CDR_LE", "stamp", "DISTROS", "DEFAULT_DISTRO", "check_distro",
           "type_hash", "qos_keyexpr", "entity_gid"]

JOINT_STATE = "sensor_msgs/msg/JointState"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
STRING = "std_msgs/msg/String"
LOG = "rcl_interfaces/msg/Log"
CLOCK = "rosgraph_msgs/msg/Clock"

# REP 2011 type-description hashes (Jazzy); tests/test_ros2.py recomputes them with rosbags
TYPE_HASHES = {
    JOINT_STATE: "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    TF_MESSAGE: "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    STRING: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    LOG: "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac",
    CLOCK: "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
}

DISTROS = ("humble", "jazzy", "kilted", "rolling")  # rmw_zenoh releases whose keys, tokens and attachments are these
DEFAULT_DISTRO = "jazzy"
HUMBLE_TYPE_HASH = "TypeHashNotSupported"


def check_distro(distro, *, field: str = "--ros2-distro") -> str:
    """`distro` if it is one of `DISTROS`, else a `WireError` naming `field`."""
    if distro not in DISTROS:
        raise WireError(f"{field}: {distro!r}; expected one of {', '.join(DISTROS)}", field=field)
    return distro


def type_hash(ros_type: str, distro: str = DEFAULT_DISTRO) -> str:
    """The type-hash segment of `ros_type`'s keys for `distro` (Humble: ``TypeHashNotSupported``)."""
    return HUMBLE_TYPE_HASH if check_distro(distro, field="ROS 2 distro") == "humble" else TYPE_HASHES[ros_type]


_SEP = "=" * 80
_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_DEPS = {  # each type a definition uses, as its .msg file spells it, and that type's fields
    "std_msgs/Header": _HEADER, "builtin_interfaces/Time": _TIME,
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
}


def _msgdef(root: str, *deps: str) -> str:
    """A ``ros2msg`` schema text as rosbag2's MCAP writer forms it (Humble's
    ``message_definition_cache.cpp``, Jazzy's ``local_message_definition_source.cpp``): the
    type's fields, then per type it uses a blank line, 80 ``=`` and ``MSG: <type as the field
    spells it>`` (``std_msgs/Header``, not the ``pkg/msg/Type`` of rosbag2's docs: its own test
    bags read ``MSG: builtin_interfaces/Time``) before that type's fields."""
    return root + "".join(f"\n{_SEP}\nMSG: {d}\n{_DEPS[d]}" for d in deps)


def _definitions(distro: str) -> dict[str, str]:
    # Humble's rcl_interfaces/msg/Log declares its level constants `byte`, Jazzy and later
    # `uint8` (the field `level` is uint8 in both): rosbags' typestores of the two distros
    level_t = "byte" if distro == "humble" else "uint8"
    log = "".join(f"{level_t} {k}={v}\n" for k, v in (("DEBUG", 10), ("INFO", 20), ("WARN", 30), ("ERROR", 40), ("FATAL", 50)))
    return {
        JOINT_STATE: _msgdef("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                             "float64[] effort\n", "std_msgs/Header", "builtin_interfaces/Time"),
        TF_MESSAGE: _msgdef("geometry_msgs/TransformStamped[] transforms\n", "geometry_msgs/TransformStamped",
                            "std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Transform",
                            "geometry_msgs/Vector3", "geometry_msgs/Quaternion"),
        STRING: "string data\n",
        LOG: _msgdef(log + "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n"
                     "string function\nuint32 line\n", "builtin_interfaces/Time"),
        CLOCK: _msgdef("builtin_interfaces/Time clock\n", "builtin_interfaces/Time"),
    }


# the ros2msg schema text of each type per distro (the only difference among the five types
# motorik writes: Humble's Log constants); MSGDEFS: the default distro's
MSGDEFS_BY_DISTRO = {d: _definitions(d) for d in DISTROS}
MSGDEFS = MSGDEFS_BY_DISTRO[DEFAULT_DISTRO]


def msgdef(ros_type: str, distro: str = DEFAULT_DISTRO) -> str:
    """The ``ros2msg`` schema text of `ros_type` in `distro`'s message definitions."""
    return MSGDEFS_BY_DISTRO[check_distro(distro, field="ROS 2 distro")][ros_type]


CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: plain CDR, little endian


def dds_type(ros_type: str) -> str:
    """``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_`` (the name rmw uses)."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def _topic_ok(topic: str) -> str:
    if not topic.startswith("/") or "//" in topic or topic.endswith("/") or not all(
            c.isalnum() or c in "_/" for c in topic):
        raise WireError(f"ROS 2 topic {topic!r}: expected an absolute name like '/joint_states' "
                        "(letters, digits, '_' and '/')")
    return topic


def data_key(topic: str, ros_type: str, domain_id: int = 0, distro: str = DEFAULT_DISTRO) -> str:
    """The rmw_zenoh key expression samples of `topic` are published on (in `distro`'s form)."""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise WireError(f"ROS 2 domain id: {domain_id!r}; expected an integer 0..232")
    return f"{domain_id}/{_topic_ok(topic)[1:]}/{dds_type(ros_type)}/{type_hash(ros_type, distro)}"


def attachment(sequence: int, timestamp_ns: int, gid: bytes) -> bytes:
    """The rmw_zenoh sample attachment: int64 sequence number, int64 source time [ns], 16-byte GID."""
    if len(gid) != 16:
        raise WireError(f"GID: {len(gid)} bytes; expected 16")
    return struct.pack("<qqB", sequence, timestamp_ns, 16) + bytes(gid)


def stamp(t_ns: int) -> tuple[int, int]:
    """``builtin_interfaces/Time`` ``(sec, nanosec)`` of a time in ns since the epoch."""
    return int(t_ns // 1_000_000_000), int(t_ns % 1_000_000_000)


# -- CDR --------------------------------------------------------------------------------------
class _Cdr:
    """Append-only CDR (little endian) writer; alignment counts from after the encapsulation."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE)

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b"\x00" * pad

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def i32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<i", v)

    def u8(self, v: int) -> None:
        self.buf += struct.pack("<B", v)

    def string(self, s: str) -> None:
        b = s.encode("utf-8")
        self.u32(len(b) + 1)
        self.buf += b + b"\x00"

    def f64s(self, a) -> None:
        """A fixed run of float64 (a struct's fields): aligned to 8, no count."""
        self.align(8)
        self.buf += np.ascontiguousarray(a, dtype="<f8").tobytes()

    def f64_seq(self, a) -> None:
        a = np.ascontiguousarray(a, dtype="<f8")
        self.u32(a.size)
        if a.size:
            self.align(8)
            self.buf += a.tobytes()

    def time(self, sec: int, nanosec: int) -> None:
        self.i32(sec)
        self.u32(nanosec)


class JointStateEncoder:
    """``sensor_msgs/msg/JointState`` CDR bytes for fixed joint names (made once, per tick cheap).

    Parameters
    ----------
    names : sequence of str
        Joint names in the model's ``q`` order.
    frame_id : str
        The header's frame (ROS leaves it empty for joint states).
    """

    def __init__(self, names: Sequence[str], frame_id: str = ""):
        self.names = [str(n) for n in names]
        self.frame_id = frame_id

    def encode(self, sec: int, nanosec: int, position, velocity, effort) -> bytes:
        """(n,) arrays [rad | m], [rad/s | m/s], [N m | N] -> CDR bytes."""
        w = _Cdr()
        w.time(sec, nanosec)
        w.string(self.frame_id)
        w.u32(len(self.names))
        for n in self.names:
            w.string(n)
        for a in (position, velocity, effort):
            w.f64_seq(a)
        return bytes(w.buf)


def encode_tf_message(sec: int, nanosec: int, parent: str | Sequence[str], children: Sequence[str], positions,
                      quaternions) -> bytes:
    """``tf2_msgs/msg/TFMessage`` CDR bytes: one ``TransformStamped`` per child frame.

    positions (k, 3) [m] and quaternions (k, 4) ``(x, y, z, w)`` of each child in its parent:
    `parent` one frame for all, or one per child (a tree: `ros2_tf.UrdfTree`).
    """
    P = np.asarray(positions, dtype=float).reshape(-1, 3)
    Q = np.asarray(quaternions, dtype=float).reshape(-1, 4)
    parents = [parent] * len(children) if isinstance(parent, str) else list(parent)
    if not len(children) == len(P) == len(Q) == len(parents):
        raise WireError(f"TFMessage: {len(children)} frames, {len(parents)} parents, {len(P)} positions, {len(Q)} rotations")
    w = _Cdr()
    w.u32(len(children))
    for parent, name, p, q in zip(parents, children, P, Q):
        w.time(sec, nanosec)
        w.string(parent)
        w.string(str(name))
        w.f64s(p)
        w.f64s(q)
    return bytes(w.buf)


def encode_clock(sec: int, nanosec: int) -> bytes:
    """``rosgraph_msgs/msg/Clock`` CDR bytes (``/clock``: the time of a simulated run)."""
    w = _Cdr()
    w.time(sec, nanosec)
    return bytes(w.buf)


def encode_string(text: str) -> bytes:
    """``std_msgs/msg/String`` CDR bytes."""
    w = _Cdr()
    w.string(text)
    return bytes(w.buf)


_LEVELS = {"fault": 40, "error": 40, "hold": 30, "overrun": 30, "warning": 30, "debug": 10}


def encode_log(sec: int, nanosec: int, kind: str, message: str, name: str) -> bytes:
    """``rcl_interfaces/msg/Log`` CDR bytes for one event (``/rosout``: rqt_console, Foxglove's Log panel)."""
    w = _Cdr()
    w.time(sec, nanosec)
    w.u8(_LEVELS.get(kind, 20))
    w.string(name)
    w.string(f"[{kind}] {message}")
    w.string("")
    w.string("")
    w.u32(0)
    return bytes(w.buf)


# -- discovery --------------------------------------------------------------------------------
# rmw's QoS enums as rmw_zenoh writes them (std::to_string of the enum value)
_RELIABLE, _BEST_EFFORT = 1, 2
_TRANSIENT_LOCAL, _VOLATILE = 1, 2
RMW_ZENOH_DEFAULT_DEPTH = 42  # rmw_zenoh's default history depth (qos.cpp); a QoS at it is left out


def qos_keyexpr(*, reliable: bool = True, transient_local: bool = False, depth: int = 10) -> str:
    """The QoS part of a liveliness token, as rmw_zenoh's ``qos_to_keyexpr``: each field only
    where it differs from rmw_zenoh's default (reliable, volatile, keep last 42, infinite
    deadline, lifespan and liveliness lease). Keep last `depth`: ``::,10:,:,:,,``."""
    reliability = "" if reliable else str(_BEST_EFFORT)
    durability = str(_TRANSIENT_LOCAL) if transient_local else ""
    depth_s = "" if depth == RMW_ZENOH_DEFAULT_DEPTH else str(int(depth))
    return f"{reliability}:{durability}:,{depth_s}:,:,:,,"


_QOS_DEFAULT = qos_keyexpr()  # reliable, volatile, keep last 10 (what ROS 2's default publisher asks)

# The QoS each channel of a ros2 log was "offered" with, as rosbag2 records them per topic
# (``offered_qos_profiles``), so that ``ros2 bag play`` republishes /robot_description and
# /tf_static latched: (reliability, durability, depth, lifespan [s] or None)
QOS_VOLATILE = ("reliable", "volatile", 10, None)  # joint states, tf, state, events
QOS_LATCHED = ("reliable", "transient_local", 1, None)  # robot_state_publisher's /robot_description, /tf_static
QOS_ROSOUT = ("reliable", "transient_local", 1000, 10)  # rcl's rosout publisher
QOS_CLOCK = ("best_effort", "volatile", 1, None)  # rclcpp's ClockQoS
_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it (Humble on)
# rmw's enum values (rmw/types.h), what Humble's rosbag2 writes for them (metadata version <= 8)
_QOS_ENUMS = {"keep_last": 1, "reliable": 1, "best_effort": 2, "transient_local": 1, "volatile": 2, "automatic": 1}


def qos_profiles_yaml(qos: tuple, distro: str = DEFAULT_DISTRO) -> str:
    """The ``offered_qos_profiles`` text of one publisher with `qos`, as `distro`'s rosbag2 writes
    it: Jazzy and later (metadata version 9) enum names; Humble integers, which are all its
    player reads (``node["history"].as<int>()`` in Humble's ``rosbag2_transport/qos.cpp``);
    durations as {sec, nsec}."""
    reliability, durability, depth, lifespan = qos
    span = _INFINITE if lifespan is None else {"sec": int(lifespan), "nsec": 0}
    enum = (lambda v: _QOS_ENUMS[v]) if check_distro(distro, field="ROS 2 distro") == "humble" else (lambda v: v)
    fields = [("history", enum("keep_last")), ("depth", depth), ("reliability", enum(reliability)),
              ("durability", enum(durability)), ("deadline", _INFINITE), ("lifespan", span),
              ("liveliness", enum("automatic")), ("liveliness_lease_duration", _INFINITE),
              ("avoid_ros_namespace_conventions", "false")]
    lines = []
    for k, (key, value) in enumerate(fields):
        lead = "- " if k == 0 else "  "
        if isinstance(value, dict):
            lines.append(f"{lead}{key}:")
            lines += [f"    {sub}: {v}" for sub, v in value.items()]
        else:
            lines.append(f"{lead}{key}: {value}")
    return "\n".join(lines)


def channel_metadata(ros_type: str, qos: tuple, distro: str = DEFAULT_DISTRO) -> dict[str, str]:
    """What `distro`'s rosbag2 puts in a channel's metadata: ``offered_qos_profiles``, and from
    Jazzy on ``topic_type_hash`` (the RIHS01 hash; Humble has none: its MCAP writer stores the
    QoS alone)."""
    meta = {"offered_qos_profiles": qos_profiles_yaml(qos, distro)}
    if distro != "humble":
        meta["topic_type_hash"] = TYPE_HASHES[ros_type]
    return meta


ROSBAG2_METADATA = "rosbag2"  # the name of rosbag2's metadata record in an MCAP bag


def rosbag2_metadata(distro: str, file_name: str) -> dict[str, str]:
    """The ``rosbag2`` metadata record `distro`'s rosbag2 writes when it opens the MCAP file
    `file_name`, which records the distro: Humble ``{"ROS_DISTRO": "humble"}``
    (``ensure_rosdistro_metadata_added``); Jazzy and later the bag's metadata as YAML (version 9,
    no messages yet: readers take the counts from the file's summary) with ``ros_distro``."""
    if check_distro(distro, field="ROS 2 distro") == "humble":
        return {"ROS_DISTRO": distro}
    never = 9223372036854775807  # rosbag2's starting time before the first message
    text = (f"version: 9\nstorage_identifier: mcap\nduration:\n  nanoseconds: 0\nstarting_time:\n"
            f"  nanoseconds_since_epoch: {never}\nmessage_count: 0\ntopics_with_message_count: []\n"
            f'compression_format: ""\ncompression_mode: ""\nrelative_file_paths:\n  - {file_name}\nfiles:\n'
            f"  - path: {file_name}\n    starting_time:\n      nanoseconds_since_epoch: {never}\n"
            f"    duration:\n      nanoseconds: 0\n    message_count: 0\ncustom_data: {{}}\nros_distro: {distro}\n")
    return {"serialized_metadata": text}


def entity_gid(token_key: str) -> bytes:
    """The 16-byte GID rmw_zenoh gives the entity whose liveliness key is `token_key`:
    XXH3-128 of the key's text, its low 64 bits then its high 64 bits, little endian."""
    h = xxhash.xxh3_128_intdigest(token_key.encode("utf-8"))
    return (h & 0xFFFF_FFFF_FFFF_FFFF).to_bytes(8, "little") + (h >> 64).to_bytes(8, "little")


def _mangle(name: str) -> str:
    return name.replace("/", "%") if name else "%"


def node_token(domain_id: int, zid: str, node_id: int, node: str, namespace: str = "") -> str:
    """The liveliness token that makes a node visible to ``ros2 node list``."""
    return f"@ros2_lv/{domain_id}/{zid}/{node_id}/{node_id}/NN/%/{_mangle(namespace)}/{node}"


def publisher_token(domain_id: int, zid: str, node_id: int, entity_id: int, node: str, topic: str, ros_type: str,
                    namespace: str = "", qos: str = _QOS_DEFAULT, distro: str = DEFAULT_DISTRO) -> str:
    """The liveliness token of a publisher (``ros2 topic list`` / ``info``)."""
    return (f"@ros2_lv/{domain_id}/{zid}/{node_id}/{entity_id}/MP/%/{_mangle(namespace)}/{node}/"
            f"{_mangle(_topic_ok(topic))}/{dds_type(ros_type)}/{type_hash(ros_type, distro)}/{qos}")
