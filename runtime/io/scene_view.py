"""The world on the wire: object poses on ``tf``, the objects' shapes as ``foxglove.SceneUpdate``,
the force/torque sensors' wrenches.

`SceneSink` is an ``on_record`` companion of `RecordSink` for runs whose records carry the
world (``record.objects``, (k, 13): position, quaternion x y z w, velocities; see
runtime/learning/world_runtime.py). Every ``tf_every`` records it publishes and logs the
objects' frames (``world`` -> object name) on the ``tf`` channel, next to the robot's links
(in a log of profile ``ros2``: ``/tf`` as ``tf2_msgs/msg/TFMessage`` CDR);
the first record and then every ``scene_every`` seconds of log time it logs a
``foxglove.SceneUpdate`` on ``motorik/<robot>/scene`` (MCAP and live view): one entity per
object, attached to its frame, as a cube, sphere or cylinder of its size and colour (a
plane as a 4 m x 4 m slab, a capsule as its cylinder and end spheres, a file object as its
bounding box is not known here and is drawn as a small marker cube). A 3D panel then shows
the ball fly and the box tip. Records that carry ``wrenches`` ((s, 6): each sensor's measured
``[F; τ]`` after the step) give one ``motorik.WrenchStamped`` per sensor and record on
``motorik/<robot>/wrench/<sensor>`` on the bus (congestion DROP) and in the log (not yet in the live view): a
Plot panel draws the contact force of ``wipe_table`` from ``.wrench.force.z``, ``motorik echo
motorik/<robot>/wrench/hand`` prints it live.
"""
from __future__ import annotations

import numpy as np

from .ros2 import messages as ros2
from .wire.keys import LogClock
from .wire.schemas import SCENE_UPDATE, WRENCH, encode_frame_transforms, encode_json, encode_wrench_values

__all__ = ["KEEP", "SceneSink", "scene_config", "scene_entities", "scene_sink_from_config"]

KEEP = object()  # ``open_log(scene=KEEP)`` (LocalIO, WriterProcess): the scene sink stays as it is


def _stamp(t_ns: int) -> dict:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _pose(z: float = 0.0) -> dict:
    return {"position": {"x": 0.0, "y": 0.0, "z": z}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def scene_entities(objects, t_ns: int) -> list[dict]:
    """One ``foxglove.SceneEntity`` (dict) per object spec (fields as ``motorik.robots.SceneObject``)."""
    out = []
    for o in objects:
        r, g, b, a = (tuple(o.color) + (1.0,))[:4] if len(o.color) == 3 else tuple(o.color)
        color = {"r": r, "g": g, "b": b, "a": a}
        e = {"timestamp": _stamp(t_ns), "frame_id": o.name, "id": o.name, "lifetime": {"sec": 0, "nsec": 0},
             "frame_locked": True, "cubes": [], "spheres": [], "cylinders": []}
        s = tuple(o.size)
        if o.shape == "box":
            e["cubes"].append({"pose": _pose(), "size": dict(zip("xyz", s)), "color": color})
        elif o.shape == "sphere":
            e["spheres"].append({"pose": _pose(), "size": dict(zip("xyz", (2 * s[0],) * 3)), "color": color})
        elif o.shape in ("cylinder", "capsule"):
            e["cylinders"].append({"pose": _pose(), "size": {"x": 2 * s[0], "y": 2 * s[0], "z": s[1]}, "color": color})
            if o.shape == "capsule":
                for z in (s[1] / 2, -s[1] / 2):
                    e["spheres"].append({"pose": _pose(z), "size": dict(zip("xyz", (2 * s[0],) * 3)), "color": color})
        elif o.shape == "plane":
            e["cubes"].append({"pose": _pose(-0.005), "size": {"x": 4.0, "y": 4.0, "z": 0.01}, "color": color})
        else:
            e["cubes"].append({"pose": _pose(), "size": {"x": 0.05, "y": 0.05, "z": 0.05}, "color": color})
        out.append(e)
    return out


class SceneSink:
    """Publishes and logs the world of `WorldTickRecord` s (see the module docstring).

    Parameters
    ----------
    objects : sequence of SceneObject-like
        The scene's objects in the simulation's order (rows of ``record.objects``).
    robot : str
    bus, logger, live : optional
        As for `RecordSink` (the bus gets the object frames on ``tf``; the scene update goes
        to the log and the live view).
    tf_every : int
        Object frames every n-th record.
    scene_every : float
        Re-send the scene update this often [s of log time] (late-joining viewers).
    sensors : sequence of ForceTorqueSensorSpec-like
        The scene's sensors in the simulation's order (rows of ``record.wrenches``; ``name``
        and ``link``: the channel and the wrench's frame).
    wrench_every : int
        A wrench message every n-th record (1: every tick, what a force plot wants).
    """

    def __init__(self, objects, robot: str, *, bus=None, logger=None, live=None, tf_every: int = 10,
                 scene_every: float = 2.0, parent_frame: str = "world", sensors=(), wrench_every: int = 1):
        self.objects = list(objects)
        self.names = [o.name for o in self.objects]
        self.bus, self.live = bus, live
        self.tf_every = max(1, int(tf_every))
        self.scene_every = float(scene_every)
        self._parent = parent_frame
        self._n = 0
        self._topic = f"motorik/{robot}/scene"
        self.sensors = [(str(x.name), str(x.link)) for x in sensors]
        self.wrench_every = max(1, int(wrench_every))
        self._wrench_topics = [f"motorik/{robot}/wrench/{name}" for name, _ in self.sensors]
        self.logger = logger

    @property
    def logger(self):
        """The log written to (None: none); setting one registers its channels and sends the
        scene update with its first record (an I/O process opens and closes logs as it runs)."""
        return self._logger

    @logger.setter
    def logger(self, logger) -> None:
        self._logger = logger
        self._last_scene = None
        self._channel = logger.channel(self._topic, SCENE_UPDATE, published=False) if logger is not None else None
        self._wrench_channels = [logger.channel(topic, WRENCH, published=self.bus is not None)
                                 for topic in self._wrench_topics] if logger is not None else []

    def _clock(self):
        clock = self.logger if self.logger is not None else self.live
        return clock.log_time if clock is not None else LogClock(0)

    def __call__(self, r, publish: bool = True) -> None:
        """Publish (unless `publish` is False: a replacement I/O process catching up) and log
        the world of record `r`; records without ``objects``/``wrenches`` pass by."""
        n = self._n
        self._n = n + 1
        if self.logger is None and self.bus is None and self.live is None:
            return  # nobody reads it: no frames encoded (the count keeps tf_every's phase)
        objects = getattr(r, "objects", None)
        wrenches = getattr(r, "wrenches", None)
        if wrenches is not None and self.sensors and n % self.wrench_every == 0 and (
                self._wrench_channels or (publish and self.bus is not None)):
            self._wrenches(r.t, wrenches, publish)
        if objects is None or not len(objects) or not self.names:
            return
        t_ns = self._clock()(r.t)
        if self.logger is not None and (self._last_scene is None or r.t - self._last_scene >= self.scene_every):
            self._last_scene = r.t
            payload = encode_json({"deletions": [], "entities": scene_entities(self.objects, t_ns)})
            self.logger.write(self._channel, payload, t_ns)
        if n % self.tf_every == 0:
            # (k, 13) in the tick's process; flat when it crossed the ring (the codec keeps dtypes, not shapes)
            states = np.asarray(objects, dtype=float).reshape(len(self.names), 13)
            payload = encode_frame_transforms(t_ns, self._parent, self.names, states[:, 0:3], states[:, 3:7])
            if publish and self.bus is not None:
                self.bus.publish_tf(payload)
            if self.logger is not None:
                if getattr(self.logger, "profile", "motorik") == "ros2":
                    # the bag's /tf is tf2_msgs/TFMessage CDR: the JSON of the bus there was a
                    # message no ROS 2 reader could decode
                    self.logger.log_tf(ros2.encode_tf_message(*ros2.stamp(t_ns), self._parent, self.names,
                                                              states[:, 0:3], states[:, 3:7]), r.t)
                else:
                    self.logger.log_tf(payload, r.t)
            if publish and self.live is not None:
                self.live.tf(payload, r.t)

    def _wrenches(self, t: float, wrenches, publish: bool) -> None:
        w = np.asarray(wrenches, dtype=float)
        if w.size != 6 * len(self.sensors):
            return  # a record of another scene: nothing of it is this sink's
        rows = w.reshape(len(self.sensors), 6).tolist()
        t_ns = self._clock()(t)
        bus = self.bus if publish else None
        for i, (name, link) in enumerate(self.sensors):
            payload = encode_wrench_values(t_ns, link, rows[i])
            if bus is not None:
                bus.publish_wrench(name, payload)
            if self._wrench_channels:
                self.logger.write(self._wrench_channels[i], payload, t_ns)


def scene_config(objects, sensors) -> dict:
    """What an I/O process needs of a scene to build its `SceneSink` (JSON-able): the objects'
    names, shapes, sizes and colours, the sensors' names and links, in the simulation's order."""
    return {"objects": [{"name": str(o.name), "shape": str(o.shape), "size": [float(x) for x in o.size],
                         "color": [float(x) for x in o.color]} for o in objects],
            "sensors": [{"name": str(x.name), "link": str(x.link)} for x in sensors]}


def scene_sink_from_config(cfg: dict, robot: str, **kw) -> "SceneSink":
    """The `SceneSink` of a `scene_config` (in the I/O process). Raises WireError for a config
    that is not one."""
    from types import SimpleNamespace

    from .errors import WireError

    try:
        objects = [SimpleNamespace(name=str(o["name"]), shape=str(o["shape"]), size=tuple(float(x) for x in o["size"]),
                                   color=tuple(float(x) for x in o["color"])) for o in cfg.get("objects", ())]
        sensors = [SimpleNamespace(name=str(x["name"]), link=str(x["link"])) for x in cfg.get("sensors", ())]
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise WireError(f"scene: {exc!r}; expected {{objects: [{{name, shape, size, color}}], sensors: [{{name, link}}]}}",
                        field="scene") from None
    return SceneSink(objects, robot, sensors=sensors, **kw)
