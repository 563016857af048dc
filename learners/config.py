"""What a learner was built with: its class and constructor arguments, comparable after a pickle.

A resumed :class:`~.session.LearningSession` compares the algorithm it is handed with the
one it saved; without this record it could only continue the pickled algorithm and ignore
the one passed in (a different class, other hyperparameters) without a word.
"""
from __future__ import annotations

import functools
import inspect

import numpy as np

__all__ = ["Configured", "describe", "differences"]


class Configured:
    """Mixin: ``self.config`` holds the constructor arguments (defaults applied) of the
    outermost ``__init__`` that ran, with arrays copied."""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        init = cls.__dict__.get("__init__")
        if init is None:
            return
        sig = inspect.signature(init)

        @functools.wraps(init)
        def __init__(self, *args, **kwargs):
            if "config" not in self.__dict__:
                bound = sig.bind(self, *args, **kwargs)
                bound.apply_defaults()
                self.config = {k: (np.array(v, copy=True) if isinstance(v, np.ndarray) else v)
                               for k, v in list(bound.arguments.items())[1:]}
            init(self, *args, **kwargs)

        cls.__init__ = __init__


def describe(obj):
    """A canonical, comparable description: nested tuples of names and plain values."""
    if isinstance(obj, Configured) or hasattr(obj, "config") and isinstance(getattr(obj, "config"), dict):
        return (type(obj).__qualname__,) + tuple((k, describe(v)) for k, v in sorted(obj.config.items()))
    if isinstance(obj, np.ndarray) or isinstance(obj, (list, tuple)) and obj and all(
            isinstance(x, (int, float, np.floating, np.integer)) for x in obj):
        a = np.asarray(obj, float)
        return ("array", a.shape, tuple(a.reshape(-1).tolist()))
    if isinstance(obj, (bool, int, float, str, type(None), np.floating, np.integer)):
        return obj.item() if hasattr(obj, "item") else obj
    if isinstance(obj, (list, tuple)):
        return tuple(describe(x) for x in obj)
    if callable(obj):
        return ("callable", f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', type(obj).__qualname__)}")
    return ("object", type(obj).__qualname__)


def _show(d) -> str:
    if isinstance(d, tuple) and d and d[0] == "array":
        vals = d[2]
        return "[" + ", ".join(f"{v:g}" for v in vals[:6]) + (", ..." if len(vals) > 6 else "") + "]"
    if isinstance(d, tuple) and d and d[0] == "callable":
        return d[1]
    if isinstance(d, tuple) and d and isinstance(d[0], str) and all(isinstance(x, tuple) and len(x) == 2 for x in d[1:]):
        return f"{d[0]}(" + ", ".join(f"{k}={_show(v)}" for k, v in d[1:]) + ")"
    return repr(d)


def differences(saved, new, prefix: str = "") -> list[str]:
    """Human-readable differences between two :func:`describe` results."""
    is_cfg = lambda d: isinstance(d, tuple) and d and isinstance(d[0], str) and d[0] not in ("array", "callable", "object") \
        and all(isinstance(x, tuple) and len(x) == 2 for x in d[1:])  # noqa: E731
    if is_cfg(saved) and is_cfg(new):
        if saved[0] != new[0]:
            return [f"{prefix or 'algorithm'}: {saved[0]} (saved) vs {new[0]} (passed)"]
        a, b = dict(saved[1:]), dict(new[1:])
        out = []
        for k in sorted(set(a) | set(b)):
            if a.get(k) != b.get(k):
                out += differences(a.get(k), b.get(k), f"{prefix}{k}" if not prefix else f"{prefix}.{k}")
        return out
    return [] if saved == new else [f"{prefix}: {_show(saved)} (saved) vs {_show(new)} (passed)"]
