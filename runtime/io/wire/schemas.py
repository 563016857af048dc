"""Payload schemas and encodings of everything motorik puts on the wire and on disk.

Every payload is compact JSON (UTF-8, no spaces) described by a JSON Schema. The same bytes
go on Zenoh (declared encoding ``application/json;<schema-name>``) and into the MCAP log
(schema encoding ``jsonschema``, message encoding ``json``), so a replay republishes exactly
what was published live and a generic viewer needs no motorik code to read a log.

Schemas
-------
``motorik.State``
    One record per tick: ``{t, mode, active: [{name, phase}], q, qd, u, errors: {name: float},
    damping, clamped, overruns, stamp_ns, poses: {frame: {position, orientation}}}``. It is flat on purpose: a Plot panel reads joint ``i`` as
    ``/motorik/<robot>/state.q[i]`` (or ``.qd[i]``, ``.u[i]``, ``.errors.<task>``). There is no
    viewer well-known joint-state schema (Foxglove has none; ``sensor_msgs/JointState`` is a
    ROS message, not JSON), so this flat record *is* the joint-state message for plots.
``motorik.Event``
    ``{t, kind, message, ...}``: anything that happens between ticks (transition fired,
    fault, safe hold, skill loaded). Extra fields are allowed.
``foxglove.FrameTransforms``
    The viewer's well-known schema for link poses, so a 3D panel can follow the robot.
``foxglove.Log``
    Each event is mirrored as a log line in the MCAP file so a Log panel follows events.
``motorik.WrenchStamped``
    A force/torque sensor's measured wrench, one channel per sensor
    (``motorik/<robot>/wrench/<sensor>``), in the field layout of ROS 2's
    ``geometry_msgs/msg/WrenchStamped``: ``{header: {stamp: {sec, nsec}, frame_id},
    wrench: {force: {x, y, z}, torque: {x, y, z}}}`` [N, N m, world-aligned axes at the
    sensor's link]; a Plot panel reads ``/motorik/<robot>/wrench/<sensor>.wrench.force.z``.
``motorik.Reply`` / ``motorik.Error`` / ``motorik.Info``
    Command replies ``{ok, request_id, result}``, error replies ``{code, message}``, and the
    ``info`` queryable's description of keys and schemas.
"""
from __future__ import annotations

import json
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import orjson

from ..errors import WireError

__all__ = [
    "WireError",
    "STATE", "EVENT", "FRAME_TRANSFORMS", "LOG", "REPLY", "ERROR", "INFO", "SCENE_UPDATE", "WRENCH",
    "SCHEMAS", "encoding_of", "schema_name_of_encoding", "schema_bytes",
    "StateEncoder", "frame_poses", "encode_event", "encode_frame_transforms", "encode_log", "encode_wrench",
    "encode_json", "decode_json", "encode_wrench_values",
]


# Names of the schemas (also the suffix of the declared Zenoh encoding).
STATE = "motorik.State"
EVENT = "motorik.Event"
FRAME_TRANSFORMS = "foxglove.FrameTransforms"
LOG = "foxglove.Log"
SCENE_UPDATE = "foxglove.SceneUpdate"
WRENCH = "motorik.WrenchStamped"
REPLY = "motorik.Reply"
ERROR = "motorik.Error"
INFO = "motorik.Info"

_NUM_ARRAY = {"type": "array", "items": {"type": ["number", "null"]}}

_STATE_SCHEMA: dict[str, Any] = {
    "title": STATE,
    "description": "motorik state record, one per tick. Plot paths: .q[i], .qd[i], .u[i], .errors.<task>.",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "simulation time [s]"},
        "mode": {
            "type": ["string", "null"],
            "description": "active mode of a hybrid automaton; for a Petri net its marking as a label "
                           "('reaching+posing', 'p*2' for two tokens, '(empty)'); outside a skill idle, paused, "
                           "holding or safe_hold",
        },
        "marking": {
            "type": ["object", "null"],
            "additionalProperties": {"type": "integer", "minimum": 1},
            "description": "a Petri net's marking {place: tokens} (marked places only; Plot: .marking.<place>); "
                           "null for an automaton and in a hold",
        },
        "limits": {
            "type": "array",
            "items": {"type": "string"},
            "description": "the joint limits that bound the command this tick, e.g. 'panda_joint6 velocity upper' "
                           "(joint, position|velocity|torque, lower|upper); empty when none did",
        },
        "active": {
            "type": "array",
            "description": "active primitives by priority, highest first",
            "items": {
                "type": "object",
                "properties": {
                    "name": {"type": "string"},
                    "phase": {"type": ["number", "null"], "description": "progress of the primitive: 0 at its start -> 1 at its end (rhythmic: 0 -> 1 every cycle) [-]"},
                },
                "required": ["name", "phase"],
            },
        },
        "q": {**_NUM_ARRAY, "description": "joint positions in the model's q order [rad | m]"},
        "qd": {**_NUM_ARRAY, "description": "joint velocities [rad/s | m/s]"},
        "u": {**_NUM_ARRAY, "description": "applied joint torques/forces [N m | N]"},
        "errors": {
            "type": "object",
            "additionalProperties": {"type": ["number", "null"]},
            "description": "task error norm per constraint [m | rad]",
        },
        "damping": {"type": ["number", "null"], "description": "solver damping used this tick [-]"},
        "clamped": {"type": "integer", "minimum": 0, "description": "number of torque-clamped joints this tick"},
        "overruns": {"type": "integer", "minimum": 0, "description": "ticks that missed their deadline so far"},
        "stamp_ns": {"type": ["integer", "null"],
                     "description": "wall clock when the tick handed over this record [ns since the Unix epoch] "
                                    "(the ROS 2 header stamp of the same tick; t is simulated time)"},
        "poses": {
            "type": "object",
            "description": "pose of each frame the skill drives, and of the robot's end effector, in the base frame "
                           "(Plot: .poses.<frame>.position.x [m], .orientation.w [-])",
            "additionalProperties": {
                "title": "foxglove.Pose", "type": "object",
                "properties": {
                    "position": {"title": "foxglove.Vector3", "type": "object",
                                 "properties": {k: {"type": "number"} for k in "xyz"}},
                    "orientation": {"title": "foxglove.Quaternion", "type": "object",
                                    "properties": {k: {"type": "number"} for k in "xyzw"}},
                },
            },
        },
    },
    # stamp_ns, poses, limits and marking are newer than the first logs: readers take them as optional
    "required": ["t", "mode", "active", "q", "qd", "u", "errors", "damping", "clamped", "overruns"],
}
_STATE_KEYS = (*_STATE_SCHEMA["required"], "stamp_ns", "poses", "limits", "marking")

_EVENT_SCHEMA: dict[str, Any] = {
    "title": EVENT,
    "description": "something that happened between ticks: transition, fault, safe hold, skill load",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "simulation time [s]"},
        "kind": {"type": "string", "description": "e.g. transition, fault, hold, loaded, started, stopped"},
        "message": {"type": "string"},
    },
    "required": ["t", "kind", "message"],
    "additionalProperties": True,
}

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}

# Foxglove's published JSON schema for foxglove.FrameTransforms (same fields and titles).
_FRAME_TRANSFORMS_SCHEMA: dict[str, Any] = {
    "title": FRAME_TRANSFORMS,
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {
        "transforms": {
            "type": "array",
            "items": {
                "title": "foxglove.FrameTransform",
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "parent_frame_id": {"type": "string"},
                    "child_frame_id": {"type": "string"},
                    "translation": {
                        "title": "foxglove.Vector3",
                        "type": "object",
                        "properties": {k: {"type": "number"} for k in "xyz"},
                    },
                    "rotation": {
                        "title": "foxglove.Quaternion",
                        "type": "object",
                        "properties": {k: {"type": "number"} for k in "xyzw"},
                    },
                },
            },
        }
    },
}

# Foxglove's foxglove.Log (levels 1 DEBUG .. 5 FATAL).
_LOG_SCHEMA: dict[str, Any] = {
    "title": LOG,
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "level": {"type": "integer", "minimum": 0, "maximum": 5},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
}

_REPLY_SCHEMA: dict[str, Any] = {
    "title": REPLY,
    "type": "object",
    "properties": {
        "ok": {"const": True},
        "request_id": {"type": ["string", "null"]},
        "result": {},
    },
    "required": ["ok", "request_id", "result"],
}

_ERROR_SCHEMA: dict[str, Any] = {
    "title": ERROR,
    "type": "object",
    "properties": {
        "code": {"type": "string", "description": "bad_request, unknown_verb, internal, ..."},
        "message": {"type": "string", "description": "names the field and what was expected"},
        "request_id": {"type": ["string", "null"]},
        "problems": {"type": "array", "items": {"type": "string"},
                     "description": "every problem when there are several (a skill load): "
                                    "'file:line:col: error|warning: message', each with the known names and the nearest one"},
    },
    "required": ["code", "message"],
}

_INFO_SCHEMA: dict[str, Any] = {
    "title": INFO,
    "type": "object",
    "properties": {
        "robot": {"type": "string"},
        "keys": {
            "type": "object",
            "additionalProperties": {
                "type": "object",
                "properties": {"key": {"type": "string"}, "encoding": {"type": "string"}, "kind": {"type": "string"}},
            },
        },
        "schemas": {"type": "object", "description": "schema name -> JSON schema"},
    },
    "required": ["robot", "keys", "schemas"],
}

_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_POSE = {"title": "foxglove.Pose", "type": "object", "properties": {
    "position": {"title": "foxglove.Vector3", **_VEC3},
    "orientation": {"title": "foxglove.Quaternion", "type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}}}
_COLOR = {"title": "foxglove.Color", "type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
_PRIMITIVE = {"type": "object", "properties": {"pose": _POSE, "size": {"title": "foxglove.Vector3", **_VEC3},
                                               "color": _COLOR}}

# Foxglove's foxglove.SceneUpdate, the fields motorik writes (entities of cubes, spheres, cylinders
# attached to the object frames of the tf channel): what a 3D panel draws the scene from.
_SCENE_UPDATE_SCHEMA: dict[str, Any] = {
    "title": SCENE_UPDATE,
    "description": "An update to the entities displayed in a 3D scene",
    "type": "object",
    "properties": {
        "deletions": {"type": "array", "items": {"type": "object"}},
        "entities": {
            "type": "array",
            "items": {
                "title": "foxglove.SceneEntity",
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "frame_id": {"type": "string"},
                    "id": {"type": "string"},
                    "lifetime": _TIME,
                    "frame_locked": {"type": "boolean"},
                    "cubes": {"type": "array", "items": {"title": "foxglove.CubePrimitive", **_PRIMITIVE}},
                    "spheres": {"type": "array", "items": {"title": "foxglove.SpherePrimitive", **_PRIMITIVE}},
                    "cylinders": {"type": "array", "items": {"title": "foxglove.CylinderPrimitive", **_PRIMITIVE}},
                },
            },
        },
    },
}

# a sensor's wrench in the field layout of geometry_msgs/msg/WrenchStamped (JSON)
_WRENCH_SCHEMA: dict[str, Any] = {
    "title": WRENCH,
    "description": "Measured force [N] and torque [N m] of a force/torque sensor, world-aligned axes at its link "
                   "(geometry_msgs/msg/WrenchStamped's fields). Plot paths: .wrench.force.z, .wrench.torque.x.",
    "type": "object",
    "properties": {
        "header": {"type": "object", "properties": {"stamp": _TIME, "frame_id": {"type": "string"}},
                   "required": ["stamp", "frame_id"]},
        "wrench": {"type": "object", "properties": {"force": {"title": "Vector3", **_VEC3},
                                                   "torque": {"title": "Vector3", **_VEC3}},
                   "required": ["force", "torque"]},
    },
    "required": ["header", "wrench"],
}

SCHEMAS: dict[str, dict[str, Any]] = {
    STATE: _STATE_SCHEMA,
    EVENT: _EVENT_SCHEMA,
    FRAME_TRANSFORMS: _FRAME_TRANSFORMS_SCHEMA,
    LOG: _LOG_SCHEMA,
    REPLY: _REPLY_SCHEMA,
    ERROR: _ERROR_SCHEMA,
    INFO: _INFO_SCHEMA,
    SCENE_UPDATE: _SCENE_UPDATE_SCHEMA,
    WRENCH: _WRENCH_SCHEMA,
}


def encoding_of(schema: str) -> str:
    """The declared payload encoding for `schema`, e.g. ``application/json;motorik.State``."""
    if schema not in SCHEMAS:
        raise WireError(f"schema: unknown schema {schema!r}; expected one of {sorted(SCHEMAS)}")
    return f"application/json;{schema}"


def schema_name_of_encoding(encoding: str) -> str | None:
    """Inverse of :func:`encoding_of`: the schema suffix of ``application/json;<name>``, or None."""
    head, _, tail = str(encoding).partition(";")
    return tail or None if head == "application/json" else None


def schema_bytes(schema: str) -> bytes:
    """The JSON Schema text of `schema` (what goes into the MCAP Schema record)."""
    return json.dumps(SCHEMAS[schema], sort_keys=True).encode()


# orjson: the state record is encoded every tick; it writes numpy arrays natively and is ~9x
# faster than json.dumps + ndarray.tolist (3.6 vs 33 us for a 7-DOF record). Its floats are the
# shortest round-trip repr, like Python's, and it writes NaN/inf as null, which JSON requires.
_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS
_dumps = orjson.dumps


def encode_json(obj: Any) -> bytes:
    """Compact UTF-8 JSON bytes of `obj` (numpy arrays and scalars included); NaN/inf become
    null so every viewer can parse the result."""
    return _dumps(obj, option=_OPTIONS)


def decode_json(payload: bytes | bytearray | memoryview | str, *, what: str = "payload") -> Any:
    """Parse a JSON payload; a malformed one raises :class:`WireError` naming line and column."""
    try:
        if isinstance(payload, memoryview):
            payload = bytes(payload)
        text = payload.decode() if isinstance(payload, (bytes, bytearray)) else payload
        return json.loads(text)
    except UnicodeDecodeError as exc:
        raise WireError(f"{what}: not UTF-8 ({exc.reason} at byte {exc.start}); expected a JSON text") from None
    except json.JSONDecodeError as exc:
        raise WireError(f"{what}: line {exc.lineno} column {exc.colno}: {exc.msg}; expected a JSON object") from None
    except RecursionError:  # issue 24: 10^5 nested arrays answered 'internal'
        raise WireError(f"{what}: nested too deeply for a JSON command body; expected a JSON object") from None
    except ValueError as exc:  # an integer over Python's 4300 digits (answered 'internal')
        raise WireError(f"{what}: {str(exc).split(';')[0]}; expected a JSON object of plain numbers") from None


class StateEncoder:
    """Serializes one state record per tick into compact ``motorik.State`` JSON bytes.

    Lives inside the tick: :meth:`encode` is called once per tick (1 kHz) and costs one
    ``orjson.dumps`` of a small dict (~4 us for 7 DOF; see ``bench/bus.py``); arrays are
    written by orjson directly (shortest round-trip floats), no per-DOF Python loop.
    """

    __slots__ = ("_record",)

    def __init__(self) -> None:
        # one dict reused every tick: only values are rebound, keys are hashed once
        self._record: dict[str, Any] = dict.fromkeys(_STATE_KEYS)

    def encode(
        self,
        t: float,
        mode: str | Mapping[str, int] | None,
        active: Sequence[Mapping[str, Any]] | Iterable[tuple[str, float]],
        q: np.ndarray,
        qd: np.ndarray,
        u: np.ndarray,
        errors: Mapping[str, float],
        damping: float | None,
        clamped: int,
        overruns: int,
        stamp_ns: int | None = None,
        poses: Mapping[str, Any] | None = None,
        limits: Sequence[str] = (),
        marking: Mapping[str, int] | None = None,
    ) -> bytes:
        """Encode one record.

        Parameters
        ----------
        t : float
            Simulation time [s].
        mode : str or None
            Active automaton mode, or the Petri net's marking label (``"reaching+posing"``).
        active : sequence of {"name", "phase"} dicts (or (name, phase) pairs)
            Active primitives, highest priority first.
        q, qd, u : ndarray, shape (n,)
            Joint positions [rad|m], velocities [rad/s|m/s], torques [N m|N].
        errors : dict name -> float
            Task error norms.
        damping : float or None
            Solver damping used this tick.
        clamped, overruns : int
            Torque-clamped joints this tick; overruns so far.
        stamp_ns : int, optional
            Wall clock of the tick [ns since the epoch].
        poses : dict frame -> {"position": {x, y, z}, "orientation": {x, y, z, w}}, optional
            Frame poses in the base frame [m, unit quaternion] (see :func:`frame_poses`).
        limits : sequence of str
            The joint limits that bound the command (``"panda_joint6 velocity upper"``).
        marking : dict place -> tokens, optional
            A Petri net's marking (None for an automaton).

        Returns
        -------
        bytes
            Compact JSON (``motorik.State``).
        """
        r = self._record
        r["t"] = float(t)
        r["mode"] = mode
        # a (name, phase) pair is the tick's form: tested by exact type first (a typing.Mapping
        # isinstance costs ~2 us a record in the I/O process)
        r["active"] = [{"name": a[0], "phase": a[1]} if type(a) is tuple or not isinstance(a, Mapping) else a
                       for a in active]
        r["q"] = np.ascontiguousarray(q, dtype=float)
        r["qd"] = np.ascontiguousarray(qd, dtype=float)
        r["u"] = np.ascontiguousarray(u, dtype=float)
        r["errors"] = errors
        r["damping"] = None if damping is None else float(damping)
        r["clamped"] = int(clamped)
        r["overruns"] = int(overruns)
        r["stamp_ns"] = None if stamp_ns is None else int(stamp_ns)
        r["poses"] = {} if poses is None else poses
        r["limits"] = limits  # a tuple of str: a JSON array
        r["marking"] = marking
        return encode_json(r)


def frame_poses(names: Sequence[str], positions: np.ndarray, quaternions_xyzw: np.ndarray) -> dict[str, Any]:
    """``{name: {"position": {x, y, z}, "orientation": {x, y, z, w}}}`` (foxglove.Pose fields) of
    positions (k, 3) [m] and quaternions (k, 4) scalar last."""
    p, qq = np.asarray(positions, dtype=float).tolist(), np.asarray(quaternions_xyzw, dtype=float).tolist()
    return {n: {"position": {"x": a[0], "y": a[1], "z": a[2]}, "orientation": {"x": b[0], "y": b[1], "z": b[2], "w": b[3]}}
            for n, a, b in zip(names, p, qq)}


def encode_event(t: float, kind: str, message: str, **fields: Any) -> bytes:
    """``motorik.Event`` bytes: ``{t [s], kind, message, **fields}``."""
    if not isinstance(kind, str) or not kind:
        raise WireError(f"event.kind: expected a non-empty string, got {kind!r}")
    return encode_json({"t": float(t), "kind": kind, "message": str(message), **fields})


def _stamp(t_ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def encode_wrench(t_ns: int, frame_id: str, wrench) -> bytes:
    """``motorik.WrenchStamped`` bytes: `wrench` (6,) ``[F; τ]`` [N, N m] stamped `t_ns` [ns
    on the log's time axis], in `frame_id` (the sensor's link)."""
    w = np.asarray(wrench, dtype=float)
    if w.shape != (6,):
        raise WireError(f"wrench: expected 6 numbers [fx, fy, fz, tx, ty, tz], got shape {w.shape}")
    return encode_wrench_values(t_ns, frame_id, w.tolist())


def encode_wrench_values(t_ns: int, frame_id: str, values: Sequence[float]) -> bytes:
    """:func:`encode_wrench` of six Python floats ``[fx, fy, fz, tx, ty, tz]`` already checked
    (the I/O process: one ``tolist`` for every sensor of a record)."""
    f0, f1, f2, t0, t1, t2 = values
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return _dumps({"header": {"stamp": {"sec": sec, "nsec": nsec}, "frame_id": frame_id},
                   "wrench": {"force": {"x": f0, "y": f1, "z": f2}, "torque": {"x": t0, "y": t1, "z": t2}}},
                  option=_OPTIONS)


def encode_frame_transforms(
    t_ns: int, parent: str, children: Sequence[str], positions: np.ndarray, quaternions_xyzw: np.ndarray
) -> bytes:
    """``foxglove.FrameTransforms`` bytes for link poses.

    Parameters
    ----------
    t_ns : int
        Timestamp [ns since the epoch used for the log's log_time].
    parent : str
        Frame all poses are expressed in (e.g. ``"world"``).
    children : sequence of str, length k
        Link (frame) names.
    positions : ndarray, shape (k, 3)
        Link origins in `parent` [m].
    quaternions_xyzw : ndarray, shape (k, 4)
        Link orientations, scalar last.
    """
    positions = np.asarray(positions, dtype=float)
    quats = np.asarray(quaternions_xyzw, dtype=float)
    k = len(children)
    if positions.shape != (k, 3) or quats.shape != (k, 4):
        raise WireError(
            f"frame transforms: expected positions ({k}, 3) and quaternions ({k}, 4), "
            f"got {positions.shape} and {quats.shape}"
        )
    stamp = _stamp(t_ns)
    p, qq = positions.tolist(), quats.tolist()
    return encode_json(
        {
            "transforms": [
                {
                    "timestamp": stamp,
                    "parent_frame_id": parent,
                    "child_frame_id": name,
                    "translation": {"x": p[i][0], "y": p[i][1], "z": p[i][2]},
                    "rotation": {"x": qq[i][0], "y": qq[i][1], "z": qq[i][2], "w": qq[i][3]},
                }
                for i, name in enumerate(children)
            ]
        }
    )


# event kind -> foxglove.Log level (2 INFO otherwise)
_LOG_LEVELS = {"fault": 4, "error": 4, "hold": 3, "overrun": 3, "warning": 3, "debug": 1}


def encode_log(t_ns: int, kind: str, message: str, name: str) -> bytes:
    """``foxglove.Log`` bytes mirroring one event (level from its kind: fault -> ERROR, ...)."""
    return encode_json(
        {"timestamp": _stamp(t_ns), "level": _LOG_LEVELS.get(kind, 2), "message": f"[{kind}] {message}", "name": name}
    )
