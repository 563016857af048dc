"""The skill file's declarations: ``constants:`` and ``learnable:`` into the expression environment."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import Problems
from .expr import Env
from .schema import check_map
from .yamlsrc import Y

__all__ = ["declare_constants", "declare_learnables"]


def declare_constants(node: Y | None, env: Env, P: Problems) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if node is None:
        return out
    for name, v in node.v.items():
        loc = node.kloc.get(name, node.loc)
        if not name.isidentifier():
            P.error(f"constant name '{name}' must be an identifier (letters, digits, _)", loc)
            continue
        if isinstance(v.v, bool) or not (isinstance(v.v, (int, float)) or isinstance(v.v, list)):
            P.error(f"constant '{name}' must be a number or a list of numbers, got {v.kind}", v.loc)
            continue
        if isinstance(v.v, list):
            if not v.v or not all(isinstance(i.v, (int, float)) and not isinstance(i.v, bool) and math.isfinite(i.v)
                                  for i in v.v):
                P.error(f"constant '{name}' must be a non-empty list of finite numbers", v.loc)
                continue
            arr = np.array([float(i.v) for i in v.v])
            arr.setflags(write=False)
            out[name] = arr
        else:
            if not math.isfinite(v.v):
                P.error(f"constant '{name}' must be finite, got {v.v}", v.loc)
                continue
            out[name] = float(v.v)
    env.constants.update(out)
    return out


def declare_learnables(node: Y | None, env: Env, P: Problems) -> None:
    if node is None:
        return
    for name, v in node.v.items():
        loc = node.kloc.get(name, node.loc)
        if not name.isidentifier():
            P.error(f"learnable name '{name}' must be an identifier", loc)
            continue
        if name in env.constants:
            P.error(f"learnable '{name}' clashes with the constant of the same name", loc)
            continue
        if isinstance(v.v, dict):
            if not check_map(v, "learnable", f"learnable '{name}'", P) or "init" not in v.v:
                continue
            init = float(v.v["init"].v)
            lo = float(v.v["low"].v) if "low" in v.v else -math.inf
            hi = float(v.v["high"].v) if "high" in v.v else math.inf
        elif isinstance(v.v, (int, float)) and not isinstance(v.v, bool) and math.isfinite(v.v):
            init, lo, hi = float(v.v), -math.inf, math.inf
        else:
            P.error(f"learnable '{name}' must be a number or {{init, low, high}}, got {v.kind}", v.loc)
            continue
        if not lo <= init <= hi:
            P.error(f"learnable '{name}': init {init} outside [{lo}, {hi}]", v.loc)
            continue
        env.param_info[name] = {"init": init, "low": lo, "high": hi, "loc": loc}
        env.params[name] = init
