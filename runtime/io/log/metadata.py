"""What a run log records about itself (the ``motorik`` metadata record), written and read in one place.

`run_metadata` is what `motorik run` and the daemon write: the skill's source and path, the
runtime config and the initial joint positions and velocities, so that ``replay --resim`` can
re-run it (the daemon adds where its run began: ``t_start``, ``t0``, the skill's state).
`read_metadata` reads one metadata record back from a complete or a killed log (the
record is written first, so a killed log has it unless it died in the first chunk);
structured values are stored as JSON text and decoded.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from ..errors import WireError

__all__ = ["METADATA_NAME", "plant_metadata", "run_metadata", "read_metadata", "read_all_metadata"]

METADATA_NAME = "motorik"


def _plain(value):
    """A JSON-able copy of a config value (arrays become nested lists)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def run_metadata(skill, config, q0, qd0=None, **extra) -> dict:
    """The metadata a run log needs so that a re-simulation reproduces it.

    ``skill`` has ``source`` and ``path``; ``config`` is a dataclass (every field is stored,
    arrays as lists, so a non-default metric or gain comes back as it was); ``q0`` [rad] and
    ``qd0`` [rad/s] (nv,) the state at the first tick (``qd0`` default zero); ``extra`` more
    JSON-able keys (the daemon's ``t_start``, ``t0``, ``skill_state``, ``pending_events``)."""
    cfg = {f.name: _plain(getattr(config, f.name)) for f in dataclasses.fields(config)}
    q0 = np.asarray(q0, dtype=float)
    qd0 = np.zeros_like(q0) if qd0 is None else np.asarray(qd0, dtype=float)
    return {"skill_source": skill.source, "skill_path": str(skill.path or ""), "config": cfg,
            "q0": q0.tolist(), "qd0": qd0.tolist(), **{k: _plain(v) for k, v in extra.items()}}


def plant_metadata(plant, address: str) -> dict:
    """What a log of a real-robot run records about its plant (``plant`` in the metadata; a
    run on DART in this process has none): its class, address, whether it is a real robot
    (``real``: `replay --resim` then reports the sim-to-real gap), its loss threshold and the
    command limits it kept."""
    caps = plant.capabilities
    limits = getattr(plant, "limits", None)
    return {"kind": type(plant).__name__, "address": str(address), "real": bool(caps.real),
            "owns_clock": bool(caps.owns_clock), "loss_cycles": getattr(plant, "loss_cycles", None),
            "command_limits": _plain(dataclasses.asdict(limits)) if limits is not None else None}


def read_all_metadata(path) -> dict[str, dict[str, str]]:
    """Every metadata record of a log, complete, killed or damaged: ``{name: {key: text}}`` (raw strings).

    Read with a bounded scan that decompresses no chunk (`LogScan(chunks=False)`): damage is
    passed over, a killed log gives what was before its torn end."""
    from mcap.records import Metadata

    from .mcap_scan import LogScan

    out: dict[str, dict[str, str]] = {}
    for record in LogScan(path, chunks=False).records():
        if isinstance(record, Metadata):
            out[record.name] = dict(record.metadata)
    return out


def read_metadata(path, name: str = METADATA_NAME) -> dict:
    """The metadata record ``name`` of a log, JSON values decoded.

    Raises WireError when the log has no such record (not a motorik run log)."""
    records = read_all_metadata(path)
    if name not in records:
        raise WireError(f"{path}: no '{name}' metadata record; not a motorik run log")
    return {k: _decode(v) for k, v in records[name].items()}


def _decode(text: str):
    try:
        return json.loads(text)
    except (TypeError, ValueError):
        return text  # a plain string (skill source, path)
