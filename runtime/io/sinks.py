"""Where tick records go: Zenoh (state, tf, events) and the MCAP log, from one encoding.

A record is serialized once (``StateEncoder``); the same bytes are published and logged,
so a replayed log is byte-identical to what subscribers saw. Link poses
(``foxglove.FrameTransforms``, for 3D viewers) are computed and sent every ``tf_every``
records only: they cost a forward kinematics pass and a JSON document per link.

Each state record carries the tick's wall clock (``stamp_ns``: the ring record's ``wall_ns``,
or the clock when the record arrives in-process) and the poses of ``frames`` (the skill's
frames and the robot's end effector), computed here from ``q`` by forward kinematics, off the
tick. With a ROS 2 mirror (``ros2_mirror.Ros2Mirror``) or a log of profile ``ros2`` the same
record also becomes ``JointState`` CDR (every non-fixed URDF joint: ``locked_joints`` at their
locked value 0, so ``robot_state_publisher`` can place the fingers), ``rosgraph_msgs/Clock``,
and the link poses ``TFMessage`` CDR as the URDF's tree (``ros2_tf.UrdfTree``: moving links on
``/tf``, the fixed ones once on ``/tf_static``). Their header stamps are on the log's time
axis, ``t0_ns + t``: the log time of the same record, and with no log the same axis anchored
at the first record's wall clock, so stamps, ``/clock`` and log times agree in fast mode too
(where the wall clock runs faster or slower than simulated time).

A `RecordSink` runs in the I/O process (``writer_main``, fed from the ring) in real-time
mode, and in the tick's own process in fast mode (``local.LocalIO``): the bytes are the same.
"""
from __future__ import annotations

import time
from math import isfinite

import numpy as np
import pinocchio as pin

from .ros2 import messages as ros2
from .errors import WireError
from .wire.keys import LogClock
from .wire.schemas import StateEncoder, encode_event, encode_frame_transforms


def _finite(q) -> bool:
    """Every entry of `q` finite (over the list: ~5x cheaper than numpy's ``isfinite().all()`` for
    7 joints, once a record in the I/O process)."""
    try:
        return all(map(isfinite, q.tolist()))
    except AttributeError:  # a sequence, not an array
        return bool(np.isfinite(np.asarray(q, dtype=float)).all())


class RecordSink:
    """``on_record``/``on_event`` callbacks of a `Runtime` that publish and log.

    Parameters
    ----------
    model : motorik.robots.RobotModel or pinocchio.Model, optional
        For link poses (its Pinocchio model; a private data object is used). None: no link
        poses (``tf_every`` is ignored).
    bus : motorik.runtime.io.wire.bus.Bus, optional
    logger : McapLogger or storage.GuardedLog, optional
    live : motorik.runtime.io.live.FoxgloveLive, optional
        Live view: gets the same state/tf/event bytes (create it with ``t0_ns=logger.t0_ns``
        so its log times match the file's).
    state_every : int
        Publish/log every n-th state record (1 = every tick).
    tf_every : int
        Publish/log link poses every n-th tick (0 = never).
    frames : sequence of str
        Frames whose poses go into every state record (``poses``); they need `model`.
    ros2 : ros2_mirror.Ros2Mirror, optional
        Mirror joint states and link poses for ROS 2 (published when ``publish``).
    joint_names : sequence of str, optional
        For the ROS 2 joint states (default: the model's joints; ``joint<i>`` without a model).
    locked_joints : sequence of str
        URDF joints the model holds fixed (at 0): appended to the ROS 2 joint states.

    ``publish=False`` (a replacement I/O process catching up on what its predecessor
    published but never wrote to disk) logs without publishing.
    """

    def __init__(self, model=None, *, bus=None, logger=None, state_every: int = 1, tf_every: int = 20,
                 parent_frame: str = "world", live=None, frames=(), ros2=None, joint_names=None, locked_joints=()):
        self.bus, self.logger, self.live, self.ros2 = bus, logger, live, ros2
        self.state_every = max(1, int(state_every))
        self._enc = StateEncoder()
        self._n = 0
        self._pin = None if model is None else (model.pin_model if hasattr(model, "pin_model") else model)
        self.tf_every = int(tf_every) if self._pin is not None else 0
        if self._pin is not None:
            self._data = self._pin.createData()
            self._links = [i for i, f in enumerate(self._pin.frames) if f.type == pin.FrameType.BODY]
            self._link_names = [self._pin.frames[i].name for i in self._links]
        self._parent = parent_frame
        self.frames = [str(f) for f in frames]
        if self.frames and self._pin is None:
            raise WireError(f"frames {self.frames}: frame poses need the robot's model (its URDF)")
        self._frame_ids = []
        for f in self.frames:
            if not self._pin.existFrame(f):
                known = [fr.name for fr in self._pin.frames]
                raise WireError(f"frames: {f!r} is not a frame of the robot; expected one of {known}", field="frames")
            self._frame_ids.append(self._pin.getFrameId(f))
        if joint_names is None:
            joint_names = (model.joint_names if hasattr(model, "joint_names") else list(self._pin.names)[1:]) \
                if self._pin is not None else None
        self._joint_names = None if joint_names is None else [str(n) for n in joint_names]
        self._locked = np.zeros(len(locked_joints))
        self._locked_names = [str(n) for n in locked_joints]
        self._js: ros2.JointStateEncoder | None = None
        self._tree = None  # ros2_tf.UrdfTree, made at the first ROS 2 tf
        self._static_sent = False
        self._ros2_t0: int | None = None  # [ns] the ROS 2 time axis without a log

    def _ros2_log(self) -> bool:
        return self.logger is not None and getattr(self.logger, "profile", "motorik") == "ros2"

    def _poses(self, q) -> dict:
        """``schemas.frame_poses`` of the frames at `q`, built here without its stacking of the
        arrays (the I/O process does this every record; tests/test_mcap_writer_equal.py holds the
        bytes equal to ``frame_poses``'s)."""
        m, d = self._pin, self._data
        pin.forwardKinematics(m, d, q)
        out = {}
        for name, i in zip(self.frames, self._frame_ids):
            x = pin.updateFramePlacement(m, d, i)
            a = x.translation.tolist()
            b = pin.Quaternion(x.rotation).coeffs().tolist()  # x, y, z, w
            out[name] = {"position": {"x": a[0], "y": a[1], "z": a[2]},
                         "orientation": {"x": b[0], "y": b[1], "z": b[2], "w": b[3]}}
        return out

    @property
    def idle(self) -> bool:
        """Nothing would be published or logged (no bus, log, live view or mirror): a record
        is then only counted, not encoded (fast mode with ``--no-log --no-bus``)."""
        return self.bus is None and self.logger is None and self.live is None and self.ros2 is None

    def __call__(self, r, publish: bool = True) -> None:
        n = self._n
        self._n = n + 1
        if self.bus is None and self.logger is None and self.live is None and self.ros2 is None:
            return  # nobody reads it: no JSON, no frame poses (the count keeps state_every's phase)
        stamp = getattr(r, "wall_ns", None)
        if stamp is None:  # in-process (LocalIO): the record arrives as the tick hands it over
            stamp = time.time_ns()
        mirror = self.ros2 if publish else None
        if n % self.state_every == 0:
            poses = self._poses(r.q) if self._frame_ids and _finite(r.q) else None
            payload = self._enc.encode(r.t, r.label, r.active, r.q, r.qd, r.u, r.errors, r.damping, r.clamped, r.overruns,
                                       stamp, poses, getattr(r, "limits", ()), getattr(r, "marking", None))
            if publish and self.bus is not None:
                self.bus.publish_state(payload)
            if self.logger is not None:
                self.logger.log_state(payload, r.t)
            if publish and self.live is not None:
                self.live.state(payload, r.t)
            ros2_log = self._ros2_log()
            if mirror is not None or ros2_log:
                ns = self._ros2_time(r.t, stamp)
                sec_ns = ros2.stamp(ns)
                q, qd, u = r.q, r.qd, r.u
                if self._locked_names:
                    q, qd, u = (np.concatenate([a, self._locked]) for a in (q, qd, u))
                js = self._joint_state_encoder(len(r.q)).encode(*sec_ns, q, qd, u)
                clock = ros2.encode_clock(*sec_ns)
                if mirror is not None:
                    mirror.joint_state(js, ns)
                    mirror.clock(clock, ns)
                if ros2_log:
                    self.logger.log_joint_state(js, r.t)
                    self.logger.log_clock(clock, r.t)
        if self.tf_every and n % self.tf_every == 0:
            self._publish_tf(r, publish, stamp)

    def _joint_state_encoder(self, n: int) -> ros2.JointStateEncoder:
        if self._js is None:
            names = self._joint_names if self._joint_names is not None else [f"joint{i}" for i in range(n)]
            self._js = ros2.JointStateEncoder(list(names) + self._locked_names)
        return self._js

    def _ros2_time(self, t: float, wall_ns: int) -> int:
        """[ns] the ROS 2 stamp of simulated time `t`: the log time, else ``t0 + t`` with t0 from
        the first record's wall clock (module docstring)."""
        clock = self.logger if self.logger is not None else self.live
        if clock is not None:
            return clock.log_time(t)
        if self._ros2_t0 is None:
            self._ros2_t0 = int(wall_ns) - int(round(t * 1e9))
        return self._ros2_t0 + int(round(t * 1e9))

    def _publish_tf(self, r, publish: bool = True, stamp: int | None = None) -> None:
        pin.framesForwardKinematics(self._pin, self._data, r.q)
        oMf = self._data.oMf
        pos = np.array([oMf[i].translation for i in self._links])
        quat = np.array([pin.Quaternion(oMf[i].rotation).coeffs() for i in self._links])  # x, y, z, w
        clock = self.logger if self.logger is not None else self.live  # stamps on the log-time axis
        t_ns = clock.log_time(r.t) if clock is not None else LogClock(0)(r.t)
        payload = encode_frame_transforms(t_ns, self._parent, self._link_names, pos, quat)
        if publish and self.bus is not None:
            self.bus.publish_tf(payload)
        ros2_log = self._ros2_log()
        if self.logger is not None and not ros2_log:
            self.logger.log_tf(payload, r.t)
        if publish and self.live is not None:
            self.live.tf(payload, r.t)
        mirror = self.ros2 if publish else None
        if mirror is not None or ros2_log:
            ns = self._ros2_time(r.t, time.time_ns() if stamp is None else stamp)
            tree = self._urdf_tree()
            if not self._static_sent:  # the fixed links, once (latched on both sides)
                self._static_sent = True
                P, Q = tree.static_poses()
                static = ros2.encode_tf_message(*ros2.stamp(ns), tree.static_parents, tree.static_children, P, Q)
                if mirror is not None:
                    mirror.tf_static(static, ns)
                if ros2_log:
                    self.logger.log_tf_static(static, r.t)
            P, Q = tree.moving_poses(oMf)  # the placements of the pass above
            cdr = ros2.encode_tf_message(*ros2.stamp(ns), tree.moving_parents, tree.moving_children, P, Q)
            if mirror is not None:
                mirror.tf(cdr, ns)
            if ros2_log:
                self.logger.log_tf(cdr, r.t)

    def _urdf_tree(self):
        if self._tree is None:
            from .ros2.tf import UrdfTree

            self._tree = UrdfTree(self._pin)
        return self._tree

    def event(self, t: float, kind: str, message: str, publish: bool = True) -> None:
        if publish and self.bus is not None:
            payload = self.bus.publish_event(t, kind, message)  # with its seq, in the log too
        else:
            payload = encode_event(t, kind, message)
        if self.logger is not None:
            self.logger.log_event(payload, t, kind=kind, message=message)
        if publish and self.live is not None:
            self.live.event(payload, t, kind, message)
