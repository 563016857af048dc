"""The optional ROS 2 mirror of a run: joint states and link poses on the keys of ROS 2's Zenoh middleware.

``motorik run --ros2`` / ``motorik daemon --ros2``: next to its own keys, the I/O process (or
``LocalIO`` in fast mode) publishes each state record as ``sensor_msgs/msg/JointState`` on
``/joint_states`` and each link-pose message as ``tf2_msgs/msg/TFMessage`` on ``/tf``, in CDR,
on the rmw_zenoh data keys (``ros2.data_key``), every sample with the rmw_zenoh attachment
(sequence number, source time, publisher GID), and declares the liveliness tokens of a node
``motorik_<robot>`` and its two publishers so ``ros2 topic list`` sees them. The robot's URDF is
not mirrored live (rmw_zenoh's transient-local history is a protocol of its own); a ``ros2``
profile log carries it on ``/robot_description``.

The mirror rides on the run's one Zenoh session: loopback only unless the run opted into more.
A ROS 2 graph finds it through the router the ROS side uses (``rmw_zenohd``, tcp/127.0.0.1:7447
by default): ``motorik run --ros2 --connect tcp/127.0.0.1:7447``.
"""
from __future__ import annotations

import os
from typing import Sequence

import zenoh

from . import ros2
from .errors import WireError

__all__ = ["Ros2Mirror", "ros2_options", "JOINT_STATES", "TF"]

JOINT_STATES, TF = "/joint_states", "/tf"


def ros2_options(domain_id=None, *, field: str = "--ros2-domain") -> dict:
    """The mirror's options, checked: ``{"domain_id": int}``.

    `domain_id` None takes ``ROS_DOMAIN_ID`` from the environment (0 when unset), as ROS does.
    Raises :class:`WireError` naming `field` (or the variable) for anything but 0..232."""
    source = field
    if domain_id is None:
        env = os.environ.get("ROS_DOMAIN_ID", "").strip()
        source, domain_id = "ROS_DOMAIN_ID", (env or "0")
    try:
        value = int(domain_id)
    except (TypeError, ValueError):
        raise WireError(f"{source}: {domain_id!r}; expected a ROS 2 domain id, an integer 0..232", field=source) from None
    if isinstance(domain_id, (bool, float)) or not 0 <= value <= 232:
        raise WireError(f"{source}: {domain_id!r}; expected a ROS 2 domain id, an integer 0..232", field=source)
    return {"domain_id": value}


class Ros2Mirror:
    """Publishers, attachments and liveliness tokens of one robot's ROS 2 mirror on a Zenoh session.

    Parameters
    ----------
    session : zenoh.Session
        The run's session (not closed by :meth:`close`).
    robot : str
        Names the node ``motorik_<robot>`` (``-`` and ``.`` become ``_``).
    joint_names : sequence of str
        In the model's ``q`` order (the JointState's ``name``).
    domain_id : int
        ROS 2 domain (the first chunk of every key).
    """

    def __init__(self, session: zenoh.Session, robot: str, joint_names: Sequence[str], *, domain_id: int = 0):
        self.session = session
        self.domain_id = ros2_options(domain_id, field="ros2.domain_id")["domain_id"]
        self.node = "motorik_" + "".join(c if c.isalnum() else "_" for c in robot)
        self.joint_states = ros2.JointStateEncoder(joint_names)
        zid = str(session.zid())
        self._js_pub = session.declare_publisher(ros2.data_key(JOINT_STATES, ros2.JOINT_STATE, self.domain_id),
                                                 congestion_control=zenoh.CongestionControl.DROP, express=True)
        self._tf_pub = session.declare_publisher(ros2.data_key(TF, ros2.TF_MESSAGE, self.domain_id),
                                                 congestion_control=zenoh.CongestionControl.DROP)
        # a GID per publisher: the session's id and the entity id, 16 bytes (rmw_zenoh hashes its own way;
        # subscribers only compare GIDs for equality)
        base = bytes.fromhex(zid.rjust(32, "0"))[-16:]
        self._gids = {1: bytes(base[:15]) + b"\x01", 2: bytes(base[:15]) + b"\x02"}
        self._seq = {1: 0, 2: 0}
        lv = session.liveliness()
        self._tokens = [
            lv.declare_token(ros2.node_token(self.domain_id, zid, 0, self.node)),
            lv.declare_token(ros2.publisher_token(self.domain_id, zid, 0, 1, self.node, JOINT_STATES, ros2.JOINT_STATE)),
            lv.declare_token(ros2.publisher_token(self.domain_id, zid, 0, 2, self.node, TF, ros2.TF_MESSAGE)),
        ]
        self.published = 0
        self._closed = False

    def _put(self, pub, entity: int, payload: bytes, stamp_ns: int) -> None:
        seq = self._seq[entity] = self._seq[entity] + 1
        pub.put(payload, attachment=ros2.attachment(seq, stamp_ns, self._gids[entity]))
        self.published += 1

    def joint_state(self, payload: bytes, stamp_ns: int) -> None:
        """Publish one ``JointState`` (CDR bytes from :attr:`joint_states`) stamped `stamp_ns` [ns since the epoch]."""
        self._put(self._js_pub, 1, payload, stamp_ns)

    def tf(self, payload: bytes, stamp_ns: int) -> None:
        """Publish one ``TFMessage`` (CDR bytes of ``ros2.encode_tf_message``)."""
        self._put(self._tf_pub, 2, payload, stamp_ns)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for t in self._tokens:
            t.undeclare()
        self._js_pub.undeclare()
        self._tf_pub.undeclare()
