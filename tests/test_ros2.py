"""ROS 2 messages without ROS: the CDR bytes, schema texts and type hashes of motorik.runtime.io.ros2.messages,
decoded and recomputed with ROS 2 message libraries from PyPI (rosbags, mcap-ros2-support)."""
import math

import numpy as np
import pytest

from motorik.runtime.io.ros2 import messages as ros2
from motorik.runtime.io.errors import WireError

rosbags_typesys = pytest.importorskip("rosbags.typesys")
STORE = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)


@pytest.mark.parametrize("ros_type", [ros2.JOINT_STATE, ros2.TF_MESSAGE, ros2.STRING, ros2.LOG, ros2.CLOCK])
def test_type_hashes_and_definitions_are_rosbags_jazzy(ros_type):
    assert ros2.TYPE_HASHES[ros_type] == STORE.hash_rihs01(ros_type)
    # rosbags' text, with a blank line before each dependency's delimiter as rosbag2's writer
    # puts it; the "MSG:" lines name the type as its field spells it (pkg/Type), as rosbag2's
    # writer does (not the pkg/msg/Type of its docs; tests/test_ros2_bag_distro.py)
    theirs = STORE.generate_msgdef(ros_type, ros_version=2)[0]
    assert ros2.MSGDEFS[ros_type] == theirs.replace("\n" + "=" * 80 + "\n", "\n\n" + "=" * 80 + "\n")
    # and the text parses back into the same types
    from rosbags.typesys import get_types_from_msg
    assert ros_type in get_types_from_msg(ros2.MSGDEFS[ros_type].split("=" * 80)[0], ros_type)


def test_joint_state_decodes_with_rosbags():
    names = ["panda_joint1", "panda_joint2", "j3"]
    q, qd, u = np.array([0.1, -0.7, 2.5]), np.array([1e-3, -2.0, 0.0]), np.array([3.0, -40.5, 1e-9])
    data = ros2.JointStateEncoder(names).encode(1_700_000_000, 123_456_789, q, qd, u)
    assert data[:4] == ros2.CDR_LE
    msg = STORE.deserialize_cdr(data, ros2.JOINT_STATE)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (1_700_000_000, 123_456_789, "")
    assert list(msg.name) == names
    np.testing.assert_array_equal(msg.position, q)
    np.testing.assert_array_equal(msg.velocity, qd)
    np.testing.assert_array_equal(msg.effort, u)
    # and byte for byte what rosbags itself would write
    assert STORE.serialize_cdr(msg, ros2.JOINT_STATE) == data


def test_tf_message_decodes_with_rosbags():
    P = np.array([[0.0, 0.0, 0.333], [0.5, -0.1, 0.7]])
    Q = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, math.sin(0.25), 0.0, math.cos(0.25)]])
    data = ros2.encode_tf_message(5, 7, "world", ["panda_link1", "panda_hand"], P, Q)
    msg = STORE.deserialize_cdr(data, ros2.TF_MESSAGE)
    assert [t.child_frame_id for t in msg.transforms] == ["panda_link1", "panda_hand"]
    assert {t.header.frame_id for t in msg.transforms} == {"world"}
    got = np.array([[t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
                    for t in msg.transforms])
    rot = np.array([[t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w]
                    for t in msg.transforms])
    np.testing.assert_array_equal(got, P)
    np.testing.assert_array_equal(rot, Q)
    assert STORE.serialize_cdr(msg, ros2.TF_MESSAGE) == data
    with pytest.raises(WireError, match="2 frames, 2 parents, 1 positions"):
        ros2.encode_tf_message(0, 0, "world", ["a", "b"], P[:1], Q)


def test_string_and_log_decode_with_rosbags():
    assert STORE.deserialize_cdr(ros2.encode_string("héllo {json}"), ros2.STRING).data == "héllo {json}"
    log = STORE.deserialize_cdr(ros2.encode_log(3, 4, "fault", "non-finite torque", "motorik/panda"), ros2.LOG)
    assert (log.level, log.name, log.msg, log.stamp.sec) == (40, "motorik/panda", "[fault] non-finite torque", 3)


def test_messages_decode_with_mcap_ros2_support_from_their_schema_text():
    """What a ROS 2 MCAP reader does: parse the ros2msg text, decode the CDR with it."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    js = ros2.JointStateEncoder(["a", "b"]).encode(1, 2, [0.5, 1.5], [0.0, -1.0], [2.0, 3.0])
    dec = factory.decoder_for("cdr", Schema(id=1, name=ros2.JOINT_STATE, encoding="ros2msg", data=ros2.MSGDEFS[ros2.JOINT_STATE].encode()))
    m = dec(js)
    assert list(m.name) == ["a", "b"] and list(m.position) == [0.5, 1.5] and list(m.effort) == [2.0, 3.0]
    tf = ros2.encode_tf_message(1, 2, "world", ["l1"], [[1.0, 2.0, 3.0]], [[0.0, 0.0, 0.0, 1.0]])
    dec = factory.decoder_for("cdr", Schema(id=2, name=ros2.TF_MESSAGE, encoding="ros2msg", data=ros2.MSGDEFS[ros2.TF_MESSAGE].encode()))
    t = dec(tf).transforms[0]
    assert t.child_frame_id == "l1" and t.transform.translation.z == 3.0 and t.transform.rotation.w == 1.0


def test_rmw_zenoh_keys_attachment_and_tokens():
    assert ros2.data_key("/joint_states", ros2.JOINT_STATE) == (
        "0/joint_states/sensor_msgs::msg::dds_::JointState_/" + STORE.hash_rihs01(ros2.JOINT_STATE))
    assert ros2.data_key("/panda/tf", ros2.TF_MESSAGE, 7).startswith("7/panda/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_")
    for bad, msg in [(("joint_states", ros2.JOINT_STATE), "expected an absolute name"),
                     (("/a b", ros2.JOINT_STATE), "expected an absolute name")]:
        with pytest.raises(WireError, match=msg):
            ros2.data_key(*bad)
    with pytest.raises(WireError, match="domain id: 300"):
        ros2.data_key("/tf", ros2.TF_MESSAGE, 300)
    gid = bytes(range(16))
    att = ros2.attachment(42, 1_700_000_000_000_000_123, gid)
    # Zenoh's serializer: int64 LE, int64 LE, then the byte sequence with its LEB128 length
    assert len(att) == 33 and att[:8] == (42).to_bytes(8, "little") and att[16] == 16 and att[17:] == gid
    assert int.from_bytes(att[8:16], "little", signed=True) == 1_700_000_000_000_000_123
    import zenoh.ext as zx  # what rmw_zenoh's zenoh::ext::Serializer writes, by zenoh's own serializer

    assert att == zx.z_serialize((zx.Int64(42), zx.Int64(1_700_000_000_000_000_123), gid)).to_bytes()
    tok = ros2.publisher_token(0, "abc", 1, 2, "motorik_panda", "/joint_states", ros2.JOINT_STATE)
    assert tok.startswith("@ros2_lv/0/abc/1/2/MP/%/%/motorik_panda/%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_")
    assert ros2.node_token(0, "abc", 1, "motorik_panda") == "@ros2_lv/0/abc/1/1/NN/%/%/motorik_panda"


def test_tokens_keys_and_gids_as_each_distros_rmw_zenoh_forms_them():
    # the QoS part names what differs from rmw_zenoh's defaults (reliable, volatile, keep last 42)
    assert ros2.qos_keyexpr() == "::,10:,:,:,,"  # ROS 2's default publisher: keep last 10
    assert ros2.qos_keyexpr(transient_local=True, depth=1) == ":1:,1:,:,:,,"  # robot_state_publisher's
    assert ros2.qos_keyexpr(reliable=False, depth=42) == "2::,:,:,:,,"
    tok = ros2.publisher_token(0, "abc", 1, 2, "motorik_panda", "/joint_states", ros2.JOINT_STATE)
    assert tok.endswith("/" + ros2.TYPE_HASHES[ros2.JOINT_STATE] + "/::,10:,:,:,,")
    # Humble has no type hashes: its rmw_zenoh writes the literal in keys and tokens
    humble = ros2.publisher_token(0, "abc", 1, 2, "motorik_panda", "/joint_states", ros2.JOINT_STATE, distro="humble")
    assert humble.split("/")[11] == "TypeHashNotSupported"
    assert ros2.data_key("/joint_states", ros2.JOINT_STATE, 0, "humble") == \
        "0/joint_states/sensor_msgs::msg::dds_::JointState_/TypeHashNotSupported"
    for distro in ("jazzy", "kilted", "rolling"):
        assert ros2.data_key("/tf", ros2.TF_MESSAGE, 0, distro).endswith(ros2.TYPE_HASHES[ros2.TF_MESSAGE])
    with pytest.raises(WireError, match=r"--ros2-distro: .iron.; expected one of humble, jazzy, kilted, rolling"):
        ros2.check_distro("iron")
    # GIDs: what rmw_zenoh's own simplified_xxhash3.cpp (Jazzy 0.2.10) gives for these keys, compiled
    # and run beside this test's first version: low 64 bits then high 64 bits, little endian
    key = lambda n: "".join(chr(97 + (i * 7) % 26) for i in range(n))
    for text, gid in [("@ros2_lv/0/abc/1/1/NN/%/%/n", "09b49b0313abd407642dab8315663161"),
                      ("", "7f498d4624c30160d8984701d306aa99"),
                      (key(3), "3c27344f007aa47ee284a163dc1def6f"), (key(17), "73409438723a639f1682bbdce28514cd"),
                      (key(129), "7c64240edcb637cf7f48b3e0a9e02ced"), (key(241), "f58f643c829d1258dd68a97ae8934212"),
                      (key(1000), "d8dbd09bdb3993032f55b7871594a846")]:
        assert ros2.entity_gid(text).hex() == gid, (len(text), ros2.entity_gid(text).hex())
