"""A demonstration from an MCAP file: a motorik log's state channel, or any topic of any MCAP.

*motorik logs.* The ``motorik/<robot>/state`` channel carries one ``motorik.State`` record per
tick (or per ``state_every`` ticks): ``t`` [s] (simulation time) and ``q`` (joint positions,
the model's order). Joint names come from the log's ``motorik`` metadata (``joint_names`` when
present, else the robot named there, loaded from the catalogue); without either they are
``q0, q1, ...``. Killed logs (no footer) are read up to their torn end (:func:`read_messages`).

*Other MCAP files* (a ROS 2 bag, a Foxglove recording, ...): name the ``topic`` and the
``field`` path of the positions in its messages. Messages may be JSON (message encoding
``json``) or ROS 2 messages in CDR (``cdr`` with a ``ros2msg`` schema, decoded by the
``mcap-ros2-support`` package). A field path is dotted attribute / key names with optional
indices or slices, several comma-separated: ``position`` (a ``sensor_msgs/msg/JointState``),
``pose.position.x,pose.position.y``, ``q[0:3]``. A ``sensor_msgs/msg/JointState`` topic needs
no field (``position``), and its channels are named by the messages' ``name``; other channels
are named by their path (``q[0]``, ``pose.position.x``). Time is the messages' log time, or
``time_field`` (a ``builtin_interfaces/Time`` stamp such as ``header.stamp``, or a number of
seconds), counted from the first message.
"""
from __future__ import annotations

import json
import os
import re

import numpy as np

from motorik.primitives.demo_io import Demonstration
from motorik.robots import RobotError

from ..errors import WireError
from .mcap_log import check_magic, read_messages, read_records
from .metadata import METADATA_NAME, read_all_metadata
from ..wire.schemas import STATE

__all__ = ["read_mcap_demonstration", "read_topic_demonstration"]

JOINT_STATE = "sensor_msgs/msg/JointState"
# samples of one demonstration (33 min at 1 kHz): the log scan bounds a file's messages by its
# size (0.5 per byte), this bounds the Python objects a demonstration keeps whatever the size
MAX_SAMPLES = 2_000_000


def _too_many(src: str, topic: str) -> WireError:
    return WireError(f"{src}: {topic}: more than {MAX_SAMPLES} samples (limit runtime.io.log.demo_mcap.MAX_SAMPLES = "
                     f"{MAX_SAMPLES}); cut the log to the demonstration (`--topic`, or a shorter recording)")


def _joint_names(meta: dict[str, str], n: int, robot: str | None) -> tuple[str, ...]:
    if "joint_names" in meta:
        try:
            names = json.loads(meta["joint_names"])
        except json.JSONDecodeError:
            names = None
        if isinstance(names, list) and len(names) == n:
            return tuple(str(x) for x in names)
    name = robot or meta.get("robot")
    if name:
        try:
            from motorik.robots import load_robot

            model = load_robot(name).model
            if len(model.joint_names) == n:
                return tuple(model.joint_names)
        except RobotError:
            pass  # a robot this installation does not know: the joints keep generic names
    return tuple(f"q{i}" for i in range(n))


def read_mcap_demonstration(path, *, robot: str | None = None, topic: str | None = None,
                            field: str | None = None, time_field: str | None = None) -> Demonstration:
    """Joint positions over time from a motorik MCAP log, or from any topic of an MCAP file.

    Parameters
    ----------
    path : str or PathLike
        The log (complete or killed).
    robot : str, optional
        Which robot's state channel (``motorik/<robot>/state``) when the log has several.
    topic : str, optional
        The state channel's topic, overriding ``robot``; or, with ``field`` (or a
        ``sensor_msgs/msg/JointState`` topic), any topic: :func:`read_topic_demonstration`.
    field, time_field : str, optional
        See :func:`read_topic_demonstration`.

    Returns
    -------
    Demonstration
        ``t`` (T,) [s] from the records' ``t``, ``y`` (T, n) from ``q``, joint names.

    Raises
    ------
    WireError
        Not an MCAP file, no (or an ambiguous) state channel, a record without ``t``/``q``
        or with a ``q`` of another length (naming the message's index).
    PrimitiveError
        The samples are not a valid demonstration (non-increasing time, NaN, one sample).
    """
    src = os.fspath(path)
    if field is not None or time_field is not None:
        if topic is None:
            raise WireError(f"{src}: field= needs topic=; expected the topic whose messages hold the positions")
        return read_topic_demonstration(src, topic, field, time_field=time_field)
    if topic is not None and not topic.endswith("/state"):
        return read_topic_demonstration(src, topic, None)
    ts: list[float] = []
    qs: list[list[float]] = []
    topics_seen: set[str] = set()
    want = topic or (f"motorik/{robot}/state" if robot else None)
    for k, m in enumerate(read_messages(src)):
        if m.schema != STATE and not m.topic.endswith("/state"):
            continue
        topics_seen.add(m.topic)
        if want is not None and m.topic != want:
            continue
        if want is None and len(topics_seen) > 1:
            raise WireError(f"{src}: several state channels ({', '.join(sorted(topics_seen))}); pass robot= or topic=")
        try:
            rec = json.loads(m.data)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise WireError(f"{src}: message {k} on {m.topic}: not JSON ({exc}); expected a motorik.State record") from None
        if not isinstance(rec, dict) or "t" not in rec or "q" not in rec:
            raise WireError(f"{src}: message {k} on {m.topic}: expected a motorik.State record with 't' and 'q'")
        q = rec["q"]
        if qs and len(q) != len(qs[0]):
            raise WireError(f"{src}: message {k} on {m.topic}: q has {len(q)} entries, earlier records {len(qs[0])}")
        if len(ts) >= MAX_SAMPLES:
            raise _too_many(src, m.topic)
        ts.append(float(rec["t"]))
        qs.append([np.nan if v is None else float(v) for v in q])
    if not ts:
        found = f"; it has {', '.join(sorted(topics_seen))}" if topics_seen else ""
        others = sorted(_topics(src) - topics_seen)
        hint = (f"; its topics are {', '.join(others)}: pass topic= and field= (e.g. --topic {others[0]} --field position)"
                if others else "")
        raise WireError(f"{src}: no state records{' on ' + want if want else ''}{found}; expected a motorik log with a "
                        f"motorik/<robot>/state channel{hint}")
    y = np.asarray(qs, dtype=float)
    meta = read_all_metadata(src).get(METADATA_NAME, {})
    if robot is None and want is not None and want.startswith("motorik/"):
        robot = want.split("/")[1]
    if robot is None:
        only = next(iter(topics_seen))
        parts = only.split("/")
        robot = parts[-2] if len(parts) >= 3 else None
    names = _joint_names(meta, y.shape[1], robot)
    return Demonstration(np.asarray(ts), y, names, src)


# ----------------------------------------------------------------------------- any topic


class _JsonDecoderFactory:
    """mcap decoder factory for ``json`` messages (mcap ships none)."""

    def decoder_for(self, message_encoding: str, schema):
        if message_encoding != "json":
            return None
        return lambda data: json.loads(bytes(data))


def _decoder_factories() -> list:
    from mcap_ros2.decoder import DecoderFactory  # ROS 2 CDR messages with ros2msg schemas

    return [DecoderFactory(), _JsonDecoderFactory()]


def _topics(src: str) -> set[str]:
    """Every topic of the file that has messages (one bounded pass: `mcap_log.read_records`)."""
    return {channel.topic for _, channel, _ in read_records(src)}


def _decoded(src: str, topic: str):
    """(schema, channel, message, decoded) of ``topic`` in log-time order.

    The messages come out of the bounded scan the log tools use (`mcap_log.read_records`:
    chunk sizes checked before decompression, a killed file read up to its torn end), not
    the stock reader, which a 147 KB chunk of 39 M messages kept busy for minutes; then they
    are put in log-time order (a foreign writer's chunks need not be)."""
    factories = _decoder_factories()
    decoders: dict[int, object] = {}
    out = []
    for schema, channel, msg in read_records(src, topics=[topic]):  # damage: a WireError naming its byte offset
        if len(out) >= MAX_SAMPLES:
            raise _too_many(src, topic)
        dec = decoders.get(channel.id)
        if dec is None:
            dec = next((d for f in factories if (d := f.decoder_for(channel.message_encoding, schema)) is not None),
                       None)
            if dec is None:
                raise WireError(f"{src}: topic {topic}: cannot decode its messages (encoding "
                                f"{channel.message_encoding!r}, schema {getattr(schema, 'name', None)!r}); expected "
                                "JSON (message encoding 'json') or ROS 2 CDR (encoding 'cdr', schema encoding 'ros2msg')")
            decoders[channel.id] = dec
        try:
            decoded = dec(msg.data)
        except Exception as exc:  # a foreign message that does not parse as its schema says
            raise WireError(f"{src}: message {len(out)} on {topic}: cannot decode it as "
                            f"{getattr(schema, 'name', None) or channel.message_encoding} ({type(exc).__name__}: {exc})") from None
        out.append((msg.log_time, len(out), schema, channel, msg, decoded))
    out.sort(key=lambda r: (r[0], r[1]))
    for _, _, schema, channel, msg, decoded in out:
        yield schema, channel, msg, decoded


_STEP = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[[^\]]*\])*)$")


def _parse_path(path: str) -> list[list]:
    """``a.b[1].c[0:3]`` -> steps ``[("a"), ("b"), 1, ("c"), slice(0, 3)]`` per comma-separated path."""
    out = []
    for one in path.split(","):
        one = one.strip()
        steps: list = []
        for part in one.split("."):
            m = _STEP.match(part)
            if m is None:
                raise WireError(f"field {path!r}: {part!r} is not a name with optional [index] or [start:stop]")
            steps.append(m.group(1))
            for idx in re.findall(r"\[([^\]]*)\]", m.group(2)):
                try:
                    if ":" in idx:
                        a, b = idx.split(":", 1)
                        steps.append(slice(int(a) if a.strip() else None, int(b) if b.strip() else None))
                    else:
                        steps.append(int(idx))
                except ValueError:
                    raise WireError(f"field {path!r}: index [{idx}] is not an integer or a slice") from None
        out.append((one, steps))
    return out


def _get(msg, steps: list, where: str):
    cur = msg
    for st in steps:
        if isinstance(st, str):
            if isinstance(cur, dict):
                if st not in cur:
                    raise WireError(f"{where}: no field {st!r} (it has {', '.join(map(str, cur)) or 'none'})")
                cur = cur[st]
            elif hasattr(cur, st):
                cur = getattr(cur, st)
            else:
                fields = [] if isinstance(cur, (int, float, str, list, tuple)) else [
                    k for k in dir(cur) if not k.startswith("_") and not callable(getattr(cur, k))]
                raise WireError(f"{where}: no field {st!r}" + (f" (it has {', '.join(fields)})" if fields else f" in a {type(cur).__name__}"))
        else:
            try:
                cur = cur[st]
            except (IndexError, TypeError, KeyError):
                raise WireError(f"{where}: cannot index a {type(cur).__name__} with {st!r}") from None
    return cur


def _numbers(value, where: str) -> list[float]:
    vals = value if isinstance(value, (list, tuple)) else (value.tolist() if hasattr(value, "tolist") else [value])
    if not isinstance(vals, list):
        vals = [vals]
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise WireError(f"{where}: {v!r} is not a number; expected the field to hold positions (numbers)")
        out.append(float(v))
    return out


def _stamp(value, where: str):
    """A ``builtin_interfaces/Time`` (sec, nanosec) as integer nanoseconds (exact: epoch
    seconds as a float would lose the microseconds), or a number of seconds as a float."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    sec = value.get("sec") if isinstance(value, dict) else getattr(value, "sec", None)
    nsec = value.get("nanosec") if isinstance(value, dict) else getattr(value, "nanosec", None)
    if not isinstance(sec, int) or not isinstance(nsec, int):
        raise WireError(f"{where}: expected a time stamp (sec, nanosec) or seconds, got {value!r}")
    return sec * 1_000_000_000 + nsec


def read_topic_demonstration(path, topic: str, field: str | None, *, time_field: str | None = None) -> Demonstration:
    """Positions over time from one topic of any MCAP file (module docstring).

    Parameters
    ----------
    path : str or PathLike
    topic : str
        The topic whose messages hold the positions.
    field : str or None
        Field path(s) of the positions; None for a ``sensor_msgs/msg/JointState`` topic
        (``position``, channels named by the messages' ``name``).
    time_field : str, optional
        Path of a time stamp in the messages; default the log time.

    Returns
    -------
    Demonstration
        ``t`` (T,) [s] from the first message, ``y`` (T, n).

    Raises
    ------
    WireError
        Not an MCAP file, no such topic (the file's topics are listed), undecodable messages,
        a missing or non-numeric field, a message whose positions have another length (each
        naming the message's index on the topic).
    PrimitiveError
        The samples are not a valid demonstration (non-increasing time, NaN, one sample).
    """
    src = os.fspath(path)
    check_magic(src)
    paths = None if field is None else _parse_path(field)
    t_steps = None if time_field is None else _parse_path(time_field)[0][1]
    ts: list[float] = []
    ys: list[list[float]] = []
    names: tuple[str, ...] | None = None
    for k, (schema, channel, _msg, dec) in enumerate(_decoded(src, topic)):
        where = f"{src}: message {k} on {topic}"
        sname = schema.name if schema is not None else ""
        if paths is None:
            if sname != JOINT_STATE:
                raise WireError(f"{src}: topic {topic} carries {sname or channel.message_encoding!r} messages; pass field= "
                                f"(the path of the positions, e.g. 'position' or 'pose.position.x,pose.position.y')")
            paths = _parse_path("position")
        row: list[float] = []
        counts = []
        for label, steps in paths:
            vals = _numbers(_get(dec, steps, f"{where}: field {label!r}"), f"{where}: field {label!r}")
            row += vals
            counts.append(len(vals))
        if ys and len(row) != len(ys[0]):
            raise WireError(f"{where}: {len(row)} positions, earlier messages {len(ys[0])}; expected a fixed number")
        if names is None:
            names = _channel_names(dec, paths, counts)
        ts.append(_stamp(_get(dec, t_steps, f"{where}: time field {time_field!r}"), f"{where}: time field {time_field!r}")
                  if t_steps is not None else int(_msg.log_time))
        ys.append(row)
    if not ts:
        raise WireError(f"{src}: no messages on topic {topic}; its topics are {', '.join(sorted(_topics(src))) or 'none'}")
    if all(isinstance(x, int) for x in ts):  # nanoseconds: subtract exactly, then to seconds
        t = np.array([x - ts[0] for x in ts], dtype=float) * 1e-9
        first = f"{ts[0] * 1e-9:.9f}"
    else:
        t = np.asarray(ts, dtype=float) - float(ts[0])
        first = f"{float(ts[0]):.9f}"
    demo = Demonstration(t, np.asarray(ys, dtype=float), names, f"{src}:{topic}")
    demo.notes.append(f"time from the first message ({'field ' + time_field if time_field else 'log time'} {first} s)")
    return demo


def _channel_names(msg, paths, counts: list[int]) -> tuple[str, ...]:
    """A JointState-like message (one path, a sibling ``name`` list as long): those names; else
    each path's label, indexed when it holds several values."""
    if len(paths) == 1:
        sibling = msg.get("name") if isinstance(msg, dict) else getattr(msg, "name", None)
        if (isinstance(sibling, (list, tuple)) and len(sibling) == counts[0]
                and all(isinstance(x, str) and x for x in sibling) and len(set(sibling)) == len(sibling)):
            return tuple(sibling)
    out: list[str] = []
    for (label, _), n in zip(paths, counts):
        out += [label] if n == 1 else [f"{label}[{i}]" for i in range(n)]
    return tuple(out)
