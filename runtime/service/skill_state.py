"""The parts of a loaded skill that outlive its source text, captured at a run's start and put back.

The daemon keeps one skill object across runs: a ``set`` command changes its DMPs' goal or
duration or a learnable parameter, and the graph's resets change a DMP's ``g``/``tau`` in the
run (they are not undone at the next ``start``). A run's log therefore records these values
as they were at its start (`skill_state`, in the metadata), and ``--resim`` puts them back on
the skill it builds from the logged source (`apply_skill_state`) before the first tick.
"""
from __future__ import annotations

import numpy as np

from ..io.errors import WireError

__all__ = ["DMP_FIELDS", "skill_state", "apply_skill_state"]

# tau before period: a rhythmic DMP's tau sets its period (2 pi tau), so the period comes last
DMP_FIELDS = ("g", "y0", "yd0", "tau", "amplitude", "period")


def _plain(value):
    return np.asarray(value, dtype=float).tolist() if np.ndim(value) else float(value)


def skill_state(skill) -> dict:
    """``{"parameters": {name: value}, "primitives": {name: {field: value}}}`` of `skill` now
    (each DMP's fields of `DMP_FIELDS` it has; vectors (n_dims,) as lists)."""
    prims = {}
    for name, spec in skill.primitives.items():
        dmp = spec.dmp
        prims[name] = {f: _plain(getattr(dmp, f)) for f in DMP_FIELDS if hasattr(type(dmp), f)}
    return {"parameters": dict(getattr(skill, "parameters", {}) or {}), "primitives": prims}


def apply_skill_state(skill, state: dict, where: str) -> None:
    """Put a `skill_state` back on `skill` (built from the same source). Raises WireError
    naming `where` and the field for a primitive, field or parameter the skill does not have."""
    if not isinstance(state, dict) or set(state) - {"parameters", "primitives"}:
        raise WireError(f"{where}: expected {{'parameters', 'primitives'}}, got {state!r:.200}", field="skill_state")
    params = state.get("parameters", {})
    if params:
        try:
            skill.set_parameters({str(k): float(v) for k, v in params.items()})
        except (TypeError, ValueError, AttributeError) as exc:
            raise WireError(f"{where}: parameters: {exc}", field="skill_state") from None
    for name, values in (state.get("primitives") or {}).items():
        spec = skill.primitives.get(name)
        if spec is None:
            raise WireError(f"{where}: primitive {name!r} is not in the logged skill; it has {sorted(skill.primitives)}",
                            field="skill_state")
        dmp = spec.dmp
        for field in DMP_FIELDS:  # in this order (see DMP_FIELDS)
            if field not in values:
                continue
            if not hasattr(type(dmp), field):
                raise WireError(f"{where}: primitive {name!r} has no DMP field {field!r}", field="skill_state")
            value = values[field]
            setattr(dmp, field, np.asarray(value, dtype=float) if isinstance(value, list) else float(value))
        unknown = set(values) - set(DMP_FIELDS)
        if unknown:
            raise WireError(f"{where}: primitive {name!r}: unknown field(s) {sorted(unknown)}; expected {DMP_FIELDS}",
                            field="skill_state")
