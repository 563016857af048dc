"""A directory of named primitives with shape matching (proposal 2.3.1.2)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .discrete import DiscreteDMP
from .errors import PrimitiveError
from .rhythmic import RhythmicDMP
from .serialization import load_primitive, save_primitive
from .validation import demonstration, positive

SHAPE_SAMPLES = 100  # samples of a normalised shape
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


def normalised_shape(t: np.ndarray, y: np.ndarray, samples: int = SHAPE_SAMPLES) -> np.ndarray:
    """Shape (samples, n) of a trajectory ``y`` (T, n) at ``t`` (T,): invariant to start,
    per-dimension (positive) scale and duration.

    Time is mapped to [0, 1] and sampled uniformly (linear interpolation); each dimension has
    its first sample subtracted and is divided by its RMS; a dimension that does not move
    (RMS below 1e-9 of the largest) becomes zeros.
    """
    u = (t - t[0]) / (t[-1] - t[0])
    grid = np.linspace(0.0, 1.0, samples)
    z = np.stack([np.interp(grid, u, c) for c in y.T], axis=1)
    z -= z[0]
    rms = np.sqrt((z * z).mean(axis=0))
    moving = rms > 1e-9 * max(float(rms.max()), 1e-300)
    z[:, moving] /= rms[moving]
    z[:, ~moving] = 0.0
    return z


def primitive_shape(dmp, samples: int = SHAPE_SAMPLES) -> np.ndarray:
    """Normalised shape of a primitive: a discrete DMP over its nominal duration, a
    rhythmic one over its third cycle (past the start transient)."""
    if isinstance(dmp, DiscreteDMP):
        dt = dmp.tau / 1000
        r = dmp.rollout(dt=dt, duration=dmp.tau)
        return normalised_shape(r.t, r.y, samples)
    if isinstance(dmp, RhythmicDMP):
        dt = dmp.period / 1000
        r = dmp.rollout(dt=dt, duration=3 * dmp.period)
        k = 2000
        return normalised_shape(r.t[k:], r.y[k:], samples)
    raise PrimitiveError(f"expected a DiscreteDMP, RhythmicDMP or (t, y), got {type(dmp).__name__}")


def shape_distance(a: np.ndarray, b: np.ndarray) -> float:
    """RMS difference of two normalised shapes (samples, n): 0 = same shape; about 1.4 for
    unrelated shapes, 2 for a mirrored one."""
    return float(np.sqrt(((a - b) ** 2).mean()))


class PrimitiveLibrary:
    """Named primitives stored as ``<directory>/<name>.json`` (:mod:`.serialization`).

    The directory is created when missing. Names: letters, digits, ``_ . -``, not starting
    with ``.`` or ``-``.
    """

    def __init__(self, directory) -> None:
        self.directory = Path(directory)
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise PrimitiveError(f"{self.directory}: cannot create library directory ({exc.strerror or exc})") from None
        self._shapes: dict[str, np.ndarray] = {}

    def _path(self, name: str) -> Path:
        if not isinstance(name, str) or not _NAME.match(name):
            raise PrimitiveError(f"name: {name!r} is not a valid primitive name (letters, digits, '_', '.', '-'; not starting with '.' or '-')")
        return self.directory / f"{name}.json"

    def names(self) -> list[str]:
        """Sorted names of the stored primitives."""
        return sorted(p.stem for p in self.directory.glob("*.json") if _NAME.match(p.stem))

    def __contains__(self, name: str) -> bool:
        return self._path(name).exists()

    def __len__(self) -> int:
        return len(self.names())

    def add(self, name: str, dmp, overwrite: bool = False) -> None:
        """Store ``dmp`` under ``name``; an existing name is an error unless ``overwrite``."""
        path = self._path(name)
        if path.exists() and not overwrite:
            raise PrimitiveError(f"name: {name!r} already in library {self.directory} (pass overwrite=True to replace it)")
        save_primitive(path, dmp)
        self._shapes[name] = primitive_shape(dmp)

    def get(self, name: str):
        """A freshly loaded copy of the primitive ``name``."""
        path = self._path(name)
        if not path.exists():
            raise PrimitiveError(f"name: no primitive {name!r} in library {self.directory}; it has {self.names()}")
        return load_primitive(path)

    def remove(self, name: str) -> None:
        path = self._path(name)
        if not path.exists():
            raise PrimitiveError(f"name: no primitive {name!r} in library {self.directory}")
        path.unlink()
        self._shapes.pop(name, None)

    def _shape_of(self, name: str) -> np.ndarray:
        if name not in self._shapes:
            self._shapes[name] = primitive_shape(self.get(name))
        return self._shapes[name]

    def match(self, query) -> tuple[str, float]:
        """Best-matching stored primitive for ``query`` and its distance.

        ``query``: a primitive, or a trajectory ``(t, y)`` with ``t`` (T,) [s] and ``y`` (T, n).
        The distance (:func:`shape_distance` of :func:`normalised_shape`) does not depend on
        start, goal, amplitude or duration. Only primitives with the query's ``n_dims``
        compete.
        """
        if isinstance(query, (DiscreteDMP, RhythmicDMP)):
            q = primitive_shape(query)
        elif isinstance(query, tuple) and len(query) == 2:
            t, y = demonstration(query[0], query[1], "query", 2)
            q = normalised_shape(t, y)
        else:
            raise PrimitiveError(f"query: expected a primitive or a (t, y) tuple, got {type(query).__name__}")
        best, best_d = None, np.inf
        for name in self.names():
            s = self._shape_of(name)
            if s.shape != q.shape:
                continue
            d = shape_distance(q, s)
            if d < best_d:
                best, best_d = name, d
        if best is None:
            raise PrimitiveError(f"query: library {self.directory} has no primitive with {q.shape[1]} dimensions")
        return best, best_d

    def add_if_novel(self, name: str, dmp, threshold: float) -> tuple[str, bool]:
        """Add ``dmp`` unless a stored primitive is within ``threshold`` (a :meth:`match`
        distance, e.g. 0.1 = 10 % of the movement's RMS).

        Returns ``(name_used, added)``: the matching primitive's name and False, or the name
        it was stored under and True (``name``, or ``name_2``, ``name_3``, ... when taken).
        """
        threshold = positive(threshold, "threshold")
        self._path(name)
        try:
            best, d = self.match(dmp)
        except PrimitiveError:
            best, d = None, np.inf
        if best is not None and d <= threshold:
            return best, False
        used, k = name, 1
        while self._path(used).exists():
            k += 1
            used = f"{name}_{k}"
        self.add(used, dmp)
        return used, True
