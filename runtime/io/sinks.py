"""Where tick records go: Zenoh (state, tf, events) and the MCAP log, from one encoding.

A record is serialized once per tick (``StateEncoder``); the same bytes are published
and logged, so a replayed log is byte-identical to what subscribers saw. Link poses
(``foxglove.FrameTransforms``, for 3D viewers) are computed and sent every
``tf_every`` ticks only: they cost a forward kinematics pass and a JSON document per link.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .keys import LogClock
from .schemas import StateEncoder, encode_event, encode_frame_transforms


class RecordSink:
    """``on_record``/``on_event`` callbacks of a `Runtime` that publish and log.

    Parameters
    ----------
    model : motorik.robots.RobotModel
        For link poses (its Pinocchio model; a private data object is used).
    bus : motorik.runtime.io.bus.Bus, optional
    logger : motorik.runtime.io.mcap_log.McapLogger, optional
    live : motorik.runtime.io.live.FoxgloveLive, optional
        Live view: gets the same state/tf/event bytes (create it with ``t0_ns=logger.t0_ns``
        so its log times match the file's).
    state_every : int
        Publish/log every n-th state record (1 = every tick).
    tf_every : int
        Publish/log link poses every n-th tick (0 = never).
    """

    def __init__(self, model, *, bus=None, logger=None, state_every: int = 1, tf_every: int = 20,
                 parent_frame: str = "world", live=None):
        self.bus, self.logger, self.live = bus, logger, live
        self.state_every = max(1, int(state_every))
        self.tf_every = int(tf_every)
        self._enc = StateEncoder()
        self._n = 0
        self._pin = model.pin_model
        self._data = self._pin.createData()
        self._links = [i for i, f in enumerate(self._pin.frames) if f.type == pin.FrameType.BODY]
        self._link_names = [self._pin.frames[i].name for i in self._links]
        self._parent = parent_frame

    def __call__(self, r) -> None:
        n = self._n
        self._n = n + 1
        if n % self.state_every == 0:
            payload = self._enc.encode(r.t, r.label, r.active, r.q, r.qd, r.u, r.errors, r.damping, r.clamped, r.overruns)
            if self.bus is not None:
                self.bus.publish_state(payload)
            if self.logger is not None:
                self.logger.log_state(payload, r.t)
            if self.live is not None:
                self.live.state(payload, r.t)
        if self.tf_every and n % self.tf_every == 0:
            self._publish_tf(r)

    def _publish_tf(self, r) -> None:
        pin.framesForwardKinematics(self._pin, self._data, r.q)
        oMf = self._data.oMf
        pos = np.array([oMf[i].translation for i in self._links])
        quat = np.array([pin.Quaternion(oMf[i].rotation).coeffs() for i in self._links])  # x, y, z, w
        clock = self.logger if self.logger is not None else self.live  # stamps on the log-time axis
        t_ns = clock.log_time(r.t) if clock is not None else LogClock(0)(r.t)
        payload = encode_frame_transforms(t_ns, self._parent, self._link_names, pos, quat)
        if self.bus is not None:
            self.bus.publish_tf(payload)
        if self.logger is not None:
            self.logger.log_tf(payload, r.t)
        if self.live is not None:
            self.live.tf(payload, r.t)

    def event(self, t: float, kind: str, message: str) -> None:
        if self.bus is not None:
            payload = self.bus.publish_event(t, kind, message)
        else:
            payload = encode_event(t, kind, message)
        if self.logger is not None:
            self.logger.log_event(payload, t, kind=kind, message=message)
        if self.live is not None:
            self.live.event(payload, t, kind, message)
