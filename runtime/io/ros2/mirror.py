"""The optional ROS 2 mirror of a run: joint states, link poses and the robot's URDF on the keys of ROS 2's Zenoh middleware.

``motorik run --ros2`` / ``motorik daemon --ros2``: next to its own keys, the I/O process (or
``LocalIO`` in fast mode) publishes each state record as ``sensor_msgs/msg/JointState`` on
``/joint_states`` (every non-fixed URDF joint), the run's time on ``/clock``, each link-pose
message as ``tf2_msgs/msg/TFMessage`` on ``/tf`` (the URDF's tree; the fixed links once on
``/tf_static``) and, once, the URDF as ``std_msgs/msg/String`` on ``/robot_description``
(``/tf_static`` and ``/robot_description`` transient local: advanced publishers with a
one-sample cache, as rmw_zenoh's, so a late ``robot_state_publisher`` or RViz gets them),
header stamps on the run's log-time axis (``sinks``), in CDR, on the rmw_zenoh data keys of the chosen distro (``ros2.data_key``;
``--ros2-distro humble|jazzy|kilted|rolling``), every sample with the rmw_zenoh attachment
(sequence number, source time, publisher GID = XXH3-128 of the publisher's liveliness key),
and declares the liveliness tokens of a node ``motorik_<robot>`` and its publishers so
``ros2 topic list`` / ``ros2 node info`` see them.

How a ROS 2 graph receives it. ROS 2 nodes on rmw_zenoh are peers that find each other through
the router ``rmw_zenohd`` (tcp/127.0.0.1:7447) by gossip, and that router does not forward
between peers (``peers_failover_brokering: false`` in its default configuration, every
distro). So the mirror does not ride on the run's own session (a peer that gossips with no
one) but on a **client** session of its own, connected to the router: a router forwards to
and from its clients. The two commands on the ROS side, then motorik's::

    ros2 run rmw_zenoh_cpp rmw_zenohd                                   # the router (once)
    RMW_IMPLEMENTATION=rmw_zenoh_cpp ros2 topic echo /joint_states      # any node
    motorik run reach --ros2 --ros2-router                              # tcp/127.0.0.1:7447

Without ``--ros2-router`` the mirror publishes on the run's own session (for a client that
connects to motorik's endpoint itself, as the tests' decoders do).
"""
from __future__ import annotations

import os
import time

import zenoh

from . import messages as ros2
from ..errors import WireError

__all__ = ["Ros2Mirror", "ros2_options", "log_distro", "JOINT_STATES", "TF", "ROBOT_DESCRIPTION", "DEFAULT_ROUTER"]

JOINT_STATES, TF, TF_STATIC, ROBOT_DESCRIPTION, CLOCK = "/joint_states", "/tf", "/tf_static", "/robot_description", "/clock"
DESCRIPTION_HEARTBEAT = 0.5  # [s] rmw_zenoh's SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD


DEFAULT_ROUTER = "tcp/127.0.0.1:7447"  # where rmw_zenohd listens by default


def ros2_options(domain_id=None, *, distro: str | None = None, router: str | None = None,
                 field: str = "--ros2-domain") -> dict:
    """The mirror's options, checked: ``{"domain_id": int, "distro": str, "router": str | None}``.

    `domain_id` None takes ``ROS_DOMAIN_ID`` from the environment (0 when unset), as ROS does.
    `distro` (default ``ros2.DEFAULT_DISTRO``) picks the key forms of that distro's rmw_zenoh;
    `router` is the endpoint of a ROS 2 router to publish through as a client (None: the run's
    own session). Raises :class:`WireError` naming `field` (or the variable) for anything but 0..232."""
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
    distro = ros2.check_distro(ros2.DEFAULT_DISTRO if distro is None else distro)
    if router is not None and (not isinstance(router, str) or "/" not in router):
        raise WireError(f"--ros2-router: {router!r}; expected an endpoint like {DEFAULT_ROUTER}", field="--ros2-router")
    return {"domain_id": value, "distro": distro, "router": router}


def log_distro(mirror: dict | None, distro: str | None = None) -> str:
    """The ROS 2 distro a ``ros2`` log is written like: `distro`, else the mirror's (`mirror`: the
    options of `ros2_options`, or None), else ``ros2.DEFAULT_DISTRO``. One run has one distro:
    a :class:`WireError` when both are given and differ."""
    mirrored = (mirror or {}).get("distro")
    if distro is not None and mirrored is not None and distro != mirrored:
        raise WireError(f"--ros2-distro: the log's {distro!r} and the mirror's {mirrored!r} differ; one run has one "
                        "distro", field="--ros2-distro")
    return ros2.check_distro(distro or mirrored or ros2.DEFAULT_DISTRO)


# [us] how long a put may wait for room in the client session's queue before it drops: zenoh's
# default (1 ms) lost 3 % of /joint_states behind a router on a busy 2-core machine (scattered,
# a few at a time); 20 ms rides out a descheduled transmit thread. The mirror publishes from
# the I/O process, never from the tick, so the wait costs no tick.
WAIT_BEFORE_DROP_US = 20_000


def _router_client_config():
    import zenoh as z

    cfg = z.Config()
    cfg.insert_json5("transport/link/tx/queue/congestion_control/drop/wait_before_drop", str(WAIT_BEFORE_DROP_US))
    return cfg


def _latched_publisher(session, key: str):
    """rmw_zenoh's transient-local publisher (depth 1): a cache late subscribers query, detectable
    by them, with sporadic heartbeats for their sample-miss recovery (rmw_publisher_data.cpp)."""
    import zenoh.ext as zext

    return zext.declare_advanced_publisher(
        session, key, cache=zext.CacheConfig(max_samples=1), publisher_detection=True,
        sample_miss_detection=zext.MissDetectionConfig(sporadic_heartbeat=DESCRIPTION_HEARTBEAT))


class Ros2Mirror:
    """Publishers, attachments and liveliness tokens of one robot's ROS 2 mirror on a Zenoh session.

    Parameters
    ----------
    session : zenoh.Session
        The run's session (not closed by :meth:`close`); unused when `router` is given.
    robot : str
        Names the node ``motorik_<robot>`` (``-`` and ``.`` become ``_``).
    domain_id : int
        ROS 2 domain (the first chunk of every key).
    distro : str
        Whose rmw_zenoh key forms (``ros2.DISTROS``).
    router : str, optional
        A ROS 2 router's endpoint: publish through it on a client session of the mirror's own
        (module docstring); a `WireError` when no router answers there.
    robot_description : str, optional
        The URDF text, published once on ``/robot_description`` (transient local, depth 1).
    """

    def __init__(self, session: zenoh.Session, robot: str, *, domain_id: int = 0,
                 distro: str = ros2.DEFAULT_DISTRO, router: str | None = None, robot_description: str | None = None):
        opts = ros2_options(domain_id, distro=distro, router=router, field="ros2.domain_id")
        self.domain_id, self.distro, self.router = opts["domain_id"], opts["distro"], opts["router"]
        self._own = None
        if self.router is not None:
            from ..wire.session import open_session

            try:
                self._own = open_session(_router_client_config(), connect=self.router, mode="client")
            except WireError as exc:
                raise WireError(f"--ros2-router: no ROS 2 router answers at {self.router} ({exc}); start it first "
                                "(`ros2 run rmw_zenoh_cpp rmw_zenohd`)", field="--ros2-router") from None
            session = self._own
        self.session = session
        self.node = "motorik_" + "".join(c if c.isalnum() else "_" for c in robot)
        zid = str(session.zid())
        lv = session.liveliness()
        self._tokens = [lv.declare_token(ros2.node_token(self.domain_id, zid, 0, self.node))]
        self._gids: dict[int, bytes] = {}
        self._seq: dict[int, int] = {}

        def declare(entity: int, topic: str, ros_type: str, qos: str) -> str:
            token = ros2.publisher_token(self.domain_id, zid, 0, entity, self.node, topic, ros_type, qos=qos,
                                         distro=self.distro)
            self._gids[entity], self._seq[entity] = ros2.entity_gid(token), 0  # the GID rmw_zenoh's graph computes
            self._tokens.append(lv.declare_token(token))
            return ros2.data_key(topic, ros_type, self.domain_id, self.distro)

        volatile = ros2.qos_keyexpr(depth=10)
        self._js_pub = session.declare_publisher(declare(1, JOINT_STATES, ros2.JOINT_STATE, volatile),
                                                 congestion_control=zenoh.CongestionControl.DROP, express=True)
        self._tf_pub = session.declare_publisher(declare(2, TF, ros2.TF_MESSAGE, volatile),
                                                 congestion_control=zenoh.CongestionControl.DROP)
        self._clock_pub = session.declare_publisher(
            declare(5, CLOCK, ros2.CLOCK, ros2.qos_keyexpr(reliable=False, depth=1)),  # rclcpp's ClockQoS
            congestion_control=zenoh.CongestionControl.DROP, reliability=zenoh.Reliability.BEST_EFFORT)
        latched = ros2.qos_keyexpr(transient_local=True, depth=1)
        self._static_pub = _latched_publisher(session, declare(4, TF_STATIC, ros2.TF_MESSAGE, latched))
        self._desc_pub = None
        self.published = 0
        self._closed = False
        if robot_description is not None:
            self._desc_pub = _latched_publisher(session, declare(3, ROBOT_DESCRIPTION, ros2.STRING, latched))
            self._put(self._desc_pub, 3, ros2.encode_string(robot_description), time.time_ns())

    @classmethod
    def from_options(cls, session, robot: str, options: dict) -> "Ros2Mirror":
        """A mirror from the options of `ros2_options` (plus ``robot_description``, the URDF text)."""
        return cls(session, robot, domain_id=options.get("domain_id", 0),
                   distro=options.get("distro", ros2.DEFAULT_DISTRO), router=options.get("router"),
                   robot_description=options.get("robot_description"))

    def _put(self, pub, entity: int, payload: bytes, stamp_ns: int) -> None:
        seq = self._seq[entity] = self._seq[entity] + 1
        pub.put(payload, attachment=ros2.attachment(seq, stamp_ns, self._gids[entity]))
        self.published += 1

    def joint_state(self, payload: bytes, stamp_ns: int) -> None:
        """Publish one ``JointState`` (CDR bytes; the sink encodes them) stamped `stamp_ns` [ns since the epoch]."""
        self._put(self._js_pub, 1, payload, stamp_ns)

    def tf(self, payload: bytes, stamp_ns: int) -> None:
        """Publish one ``TFMessage`` (CDR bytes of ``ros2.encode_tf_message``)."""
        self._put(self._tf_pub, 2, payload, stamp_ns)

    def tf_static(self, payload: bytes, stamp_ns: int) -> None:
        """Publish the static transforms (``TFMessage`` CDR), latched: once per run."""
        self._put(self._static_pub, 4, payload, stamp_ns)

    def clock(self, payload: bytes, stamp_ns: int) -> None:
        """Publish one ``rosgraph_msgs/msg/Clock`` (CDR): the run's time for ``use_sim_time`` nodes."""
        self._put(self._clock_pub, 5, payload, stamp_ns)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for t in self._tokens:
            t.undeclare()
        for pub in (self._js_pub, self._tf_pub, self._clock_pub, self._static_pub, self._desc_pub):
            if pub is not None:
                pub.undeclare()
        if self._own is not None:
            self._own.close()
