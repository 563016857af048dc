"""Versioned JSON file format of a primitive; exact round trip.

One JSON object per file::

    {"format": "motorik-primitive", "version": 1, "type": "DiscreteDMP" | "RhythmicDMP",
     "n_dims": n, "n_basis": N, "alpha_z": float, "beta_z": float,
     "channels": [kind per dimension],
     "theta": [n * N floats, layout of DMP.theta],
     # DiscreteDMP
     "tau": float [s], "alpha_s": float, "y0": [n], "g": [n],
     "scale_reference": [n floats or null (= fixed amplitude)],
     # RhythmicDMP
     "period": float [s], "amplitude": [n], "g": [n], "y0": [n], "yd0": [n],
     "n_cycles": int or null}

Floats are written with Python's shortest round-trip repr, so loading gives back the exact
same numbers. Unknown keys are rejected (a misspelt field is an error, not a default).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .discrete import DiscreteDMP
from .errors import PrimitiveError
from .rhythmic import RhythmicDMP

FORMAT = "motorik-primitive"
VERSION = 1
SUPPORTED_VERSIONS = (1,)

_COMMON = ("format", "version", "type", "n_dims", "n_basis", "alpha_z", "beta_z", "channels", "theta")
_FIELDS = {
    "DiscreteDMP": _COMMON + ("tau", "alpha_s", "y0", "g", "scale_reference"),
    "RhythmicDMP": _COMMON + ("period", "amplitude", "g", "y0", "yd0", "n_cycles"),
}


def _floats(a) -> list:
    return [float(x) for x in np.asarray(a).reshape(-1)]


def primitive_to_dict(dmp) -> dict:
    """The file's JSON object for ``dmp`` (DiscreteDMP or RhythmicDMP)."""
    rec = {"format": FORMAT, "version": VERSION, "type": type(dmp).__name__,
           "n_dims": dmp.n_dims, "n_basis": dmp.n_basis, "alpha_z": dmp.alpha_z,
           "beta_z": dmp.beta_z, "channels": list(dmp.channel_kinds), "theta": _floats(dmp.theta)}
    if isinstance(dmp, DiscreteDMP):
        rec.update(tau=dmp.tau, alpha_s=dmp.alpha_s, y0=_floats(dmp.y0), g=_floats(dmp.g),
                   scale_reference=[None if math.isnan(x) else x for x in _floats(dmp.scale_reference)])
    elif isinstance(dmp, RhythmicDMP):
        rec.update(period=dmp.period, amplitude=_floats(dmp.amplitude), g=_floats(dmp.g),
                   y0=_floats(dmp.y0), yd0=_floats(dmp.yd0), n_cycles=dmp.n_cycles)
    else:
        raise PrimitiveError(f"save_primitive: expected a DiscreteDMP or RhythmicDMP, got {type(dmp).__name__}")
    return rec


def primitive_from_dict(rec: dict, where: str = "primitive"):
    """Rebuild the primitive from its JSON object; ``where`` prefixes error messages."""
    if not isinstance(rec, dict):
        raise PrimitiveError(f"{where}: expected a JSON object, got {type(rec).__name__}")
    if rec.get("format") != FORMAT:
        raise PrimitiveError(f"{where}: field 'format' is {rec.get('format')!r}, expected {FORMAT!r}")
    version = rec.get("version")
    if version not in SUPPORTED_VERSIONS or isinstance(version, bool):
        raise PrimitiveError(f"{where}: unknown file version {version!r}; this motorik reads versions {list(SUPPORTED_VERSIONS)}")
    kind = rec.get("type")
    if kind not in _FIELDS:
        raise PrimitiveError(f"{where}: field 'type' is {kind!r}, expected one of {sorted(_FIELDS)}")
    fields = _FIELDS[kind]
    missing = [f for f in fields if f not in rec]
    if missing:
        raise PrimitiveError(f"{where}: missing field(s) {missing} for {kind}")
    extra = sorted(set(rec) - set(fields))
    if extra:
        raise PrimitiveError(f"{where}: unknown field(s) {extra} for {kind} version {version}")
    try:
        common = dict(n_dims=rec["n_dims"], n_basis=rec["n_basis"], alpha_z=rec["alpha_z"],
                      beta_z=rec["beta_z"], channels=rec["channels"], theta=rec["theta"])
        if kind == "DiscreteDMP":
            ref = [math.nan if x is None else x for x in rec["scale_reference"]]
            return DiscreteDMP(tau=rec["tau"], alpha_s=rec["alpha_s"], y0=rec["y0"], g=rec["g"],
                               scale_reference=ref, **common)
        return RhythmicDMP(period=rec["period"], amplitude=rec["amplitude"], g=rec["g"],
                           y0=rec["y0"], yd0=rec["yd0"], n_cycles=rec["n_cycles"], **common)
    except PrimitiveError as exc:
        raise PrimitiveError(f"{where}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise PrimitiveError(f"{where}: malformed field ({exc})") from None


def save_primitive(path, dmp) -> Path:
    """Write ``dmp`` to ``path`` (JSON, atomically: a crash leaves the old file or none)."""
    path = Path(path)
    text = json.dumps(primitive_to_dict(dmp), indent=1, allow_nan=False)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_primitive(path):
    """Read a primitive written by :func:`save_primitive` -> DiscreteDMP | RhythmicDMP."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise PrimitiveError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        rec = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PrimitiveError(f"{path}:{exc.lineno}:{exc.colno}: invalid JSON ({exc.msg})") from None
    return primitive_from_dict(rec, str(path))
