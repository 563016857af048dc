"""``cmd/set`` on a skill: a learnable parameter, or a primitive's goal or duration (the daemon and --resim).

One function checks the body and applies it, so that the daemon and a re-simulation of its
log (`service.resim`, which replays the logged, resolved body) change a skill the same way.
"""
from __future__ import annotations

import math

import numpy as np

from motorik.errors import MotorikError

from ..io.errors import WireError
from .command_body import field, only

__all__ = ["apply_set"]


def apply_set(skill, body: dict) -> tuple[dict, str]:
    """Check ``body`` and apply it to ``skill``: ``{"name", "value"}`` (a learnable parameter)
    or ``{"primitive", "param": "g" | "tau", "value"}`` (goal (n_dims,) or duration [s]).

    Returns ``(resolved body, what it did)``: the body as applied (the value as a float or a
    float list), which is what a run's log records. Raises WireError (or the skill's
    SkillError for a parameter outside its bounds) naming the field; nothing changes then."""
    value = body.get("value")
    if "name" in body:
        only(body, "set", "name", "value")
        name = field(body, "name", str, "set")
        params = getattr(skill, "parameters", {}) or {}
        if name not in params:
            raise WireError(f"cmd/set: field 'name': unknown parameter {name!r}; parameters: {sorted(params)}")
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise WireError("cmd/set: field 'value' must be a finite number")
        skill.set_parameter(name, float(value))
        return {"name": name, "value": float(value)}, f"parameter {name!r} = {float(value)!r}"
    only(body, "set", "primitive", "param", "value")
    prim = field(body, "primitive", str, "set")
    param = field(body, "param", str, "set")
    specs = skill.primitives
    if prim not in specs:
        raise WireError(f"cmd/set: field 'primitive': unknown primitive {prim!r}; primitives: {sorted(specs)}")
    if param not in ("g", "tau"):
        raise WireError(f"cmd/set: field 'param': {param!r}; settable: 'g' (goal), 'tau' (duration)")
    dmp = specs[prim].dmp
    if param == "tau":
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not (math.isfinite(value) and value > 0):
            raise WireError("cmd/set: field 'value': tau must be a positive number of seconds")
        try:
            dmp.tau = float(value)
        except MotorikError as exc:  # outside the DMP's duration bounds: refused, tau unchanged
            raise WireError(f"cmd/set: field 'value': {exc}", field="value", value=float(value)) from None
        resolved = float(value)
    else:
        ok = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        arr = np.asarray(value, dtype=float) if ok else None
        if arr is None or arr.shape != (dmp.n_dims,) or not np.isfinite(arr).all():
            raise WireError(f"cmd/set: field 'value': goal of {prim!r} must be a list of {dmp.n_dims} finite numbers")
        dmp.g = arr
        resolved = arr.tolist()
    return ({"primitive": prim, "param": param, "value": resolved},
            f"{param} of primitive {prim!r} = {np.asarray(value, dtype=float).tolist()!r}")
