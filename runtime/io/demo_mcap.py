"""A recorded motorik run as a demonstration: the state channel of an MCAP log.

The ``motorik/<robot>/state`` channel carries one ``motorik.State`` record per tick (or per
``state_every`` ticks): ``t`` [s] (simulation time) and ``q`` (joint positions, the model's
order). Joint names come from the log's ``motorik`` metadata (``joint_names`` when present,
else the robot named there, loaded from the catalogue); without either they are ``q0, q1, ...``.
Killed logs (no footer) are read up to their torn end (:func:`read_messages`).
"""
from __future__ import annotations

import json
import os

import numpy as np

from motorik.primitives.demo_io import Demonstration
from motorik.robots import RobotError

from .errors import WireError
from .mcap_log import read_messages
from .metadata import METADATA_NAME, read_all_metadata
from .schemas import STATE

__all__ = ["read_mcap_demonstration"]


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


def read_mcap_demonstration(path, *, robot: str | None = None, topic: str | None = None) -> Demonstration:
    """Joint positions over time from a motorik MCAP log.

    Parameters
    ----------
    path : str or PathLike
        The log (complete or killed).
    robot : str, optional
        Which robot's state channel (``motorik/<robot>/state``) when the log has several.
    topic : str, optional
        The state channel's topic, overriding ``robot``.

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
        ts.append(float(rec["t"]))
        qs.append([np.nan if v is None else float(v) for v in q])
    if not ts:
        found = f"; it has {', '.join(sorted(topics_seen))}" if topics_seen else ""
        raise WireError(f"{src}: no state records{' on ' + want if want else ''}{found}; expected a motorik log with a motorik/<robot>/state channel")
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
