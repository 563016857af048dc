"""Reading recorded demonstrations (CSV, NPZ) into one checked :class:`Demonstration`.

A demonstration is a sampled movement: times ``t`` (T,) [s] and positions ``y`` (T, n), one
column per named channel (a joint [rad | m], or a task coordinate). The readers refuse, with a
:class:`PrimitiveError` naming file, line and column, everything that would otherwise give a
wrong parse: missing or duplicate columns, cells that are not numbers, runs of missing values
(NaN), time that does not increase, too few samples. Nothing is dropped or truncated silently;
short NaN gaps are interpolated only when asked (``max_gap``) and that is recorded in
:attr:`Demonstration.notes`.

A flat (motionless) signal is valid data and is accepted here; :func:`segment` returns an
empty segmentation with the reason for it.

CSV layout::

    t,shoulder,elbow        # header: first column t [s], then one name per channel
    0.000,0.10,-0.20
    0.005,0.11,-0.19
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field

import numpy as np

from .errors import PrimitiveError

MIN_DEMO_SAMPLES = 2  # one sample is not a movement; segmentation asks for more on its own

__all__ = ["Demonstration", "read_csv", "read_npz", "read_demonstration", "check_demonstration"]


@dataclass
class Demonstration:
    """A recorded movement.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Sample times [s], strictly increasing.
    y : ndarray, shape (T, n)
        Positions, one column per channel (units of the channel: [rad], [m], ...).
    names : tuple of str, length n
        Channel names (joint names when recorded on a robot).
    source : str
        Where it came from (file path, or a description).
    notes : list of str
        What the reader changed (interpolated gaps), empty when the data were used as read.
    """

    t: np.ndarray
    y: np.ndarray
    names: tuple[str, ...]
    source: str = "<memory>"
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.t, self.y = check_demonstration(self.t, self.y, self.source, self.names)
        self.names = tuple(str(n) for n in self.names)

    @property
    def n_dims(self) -> int:
        return self.y.shape[1]

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    def select(self, names) -> "Demonstration":
        """The demonstration restricted to (and reordered as) the channels ``names``."""
        missing = [n for n in names if n not in self.names]
        if missing:
            raise PrimitiveError(f"{self.source}: no channel(s) {', '.join(map(repr, missing))}; it has {', '.join(self.names)}")
        idx = [self.names.index(n) for n in names]
        return Demonstration(self.t.copy(), self.y[:, idx].copy(), tuple(names), self.source, list(self.notes))


def check_demonstration(t, y, source: str = "<memory>", names=None) -> tuple[np.ndarray, np.ndarray]:
    """Validated ``(t (T,), y (T, n))`` as float arrays; raises :class:`PrimitiveError`.

    Checks: shapes agree, at least two samples, every value finite (NaN runs are reported
    with their first and last sample), time strictly increasing. A 1-D ``y`` is one channel.
    """
    try:
        t = np.asarray(t, dtype=float)
        y = np.asarray(y, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PrimitiveError(f"{source}: t and y must be arrays of numbers ({exc})") from None
    if t.ndim != 1:
        raise PrimitiveError(f"{source}: t must have shape (T,), got {t.shape}")
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] != t.shape[0]:
        raise PrimitiveError(f"{source}: y must have shape (T, n) with T = len(t) = {t.shape[0]}, got {y.shape}")
    if y.shape[1] == 0:
        raise PrimitiveError(f"{source}: y has no channels (shape {y.shape}); expected at least one column besides t")
    if names is not None and len(names) != y.shape[1]:
        raise PrimitiveError(f"{source}: {len(names)} channel names for {y.shape[1]} columns of y")
    if t.shape[0] < MIN_DEMO_SAMPLES:
        raise PrimitiveError(f"{source}: {t.shape[0]} sample(s); a demonstration needs at least {MIN_DEMO_SAMPLES} (expected one row per time step)")
    if not np.isfinite(t).all():
        i = int(np.argmax(~np.isfinite(t)))
        raise PrimitiveError(f"{source}: t[{i}] = {t[i]}; expected finite times [s]")
    bad = ~np.isfinite(y)
    if bad.any():
        j = int(np.argmax(bad.any(axis=0)))
        i0, i1 = _first_run(bad[:, j])
        label = names[j] if names is not None else f"column {j}"
        raise PrimitiveError(
            f"{source}: channel {label!r} has {int(bad[:, j].sum())} non-finite value(s), first run at samples {i0}..{i1} "
            f"(t = {t[i0]:.6g}..{t[i1]:.6g} s); expected finite numbers (interpolate short gaps with max_gap=)"
        )
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0))
        raise PrimitiveError(
            f"{source}: time not strictly increasing at sample {i + 1} (t[{i}] = {float(t[i])!r}, t[{i + 1}] = {float(t[i + 1])!r}); "
            f"expected increasing t [s]"
        )
    return t, y


def _first_run(mask: np.ndarray) -> tuple[int, int]:
    """First and last index of the first run of True in ``mask`` (which has one)."""
    i0 = int(np.argmax(mask))
    rest = mask[i0:]
    n = int(np.argmin(rest)) if not rest.all() else rest.size
    return i0, i0 + n - 1


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """All runs of True as (first, last) index pairs."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def _fill_gaps(t: np.ndarray, y: np.ndarray, names, max_gap: int, source: str, line_of) -> tuple[np.ndarray, list[str]]:
    """Linearly interpolate NaN runs of at most ``max_gap`` samples; longer runs are an error."""
    notes: list[str] = []
    y = y.copy()
    for j in range(y.shape[1]):
        bad = ~np.isfinite(y[:, j])
        if not bad.any():
            continue
        for i0, i1 in _runs(bad):
            n = i1 - i0 + 1
            where = f"{line_of(i0)}..{line_of(i1)}"
            if i0 == 0 or i1 == y.shape[0] - 1:
                raise PrimitiveError(
                    f"{source}: {where}: column {names[j]!r} has {n} missing value(s) at the "
                    f"{'start' if i0 == 0 else 'end'}; expected numbers (a gap at the ends cannot be interpolated; trim the file)"
                )
            if n > max_gap:
                raise PrimitiveError(
                    f"{source}: {where}: column {names[j]!r} has a run of {n} missing value(s) (NaN); "
                    f"expected numbers (at most max_gap={max_gap} consecutive missing values are interpolated)"
                )
        good = ~bad
        y[bad, j] = np.interp(t[bad], t[good], y[good, j])
        notes.append(f"column {names[j]!r}: {int(bad.sum())} missing value(s) interpolated linearly")
    return y, notes


def read_csv(path, channels=None, *, max_gap: int = 0) -> Demonstration:
    """Read a CSV demonstration: header ``t,<name>,...``, one row per sample.

    Parameters
    ----------
    path : str or PathLike
        The file.
    channels : sequence of str, optional
        Channel names that must be present; the result holds exactly these, in this order.
        Default: every column after ``t``.
    max_gap : int
        Longest run of missing values (empty cell or ``nan``) per column that is linearly
        interpolated; 0 (default) refuses any missing value.

    Returns
    -------
    Demonstration
        ``t`` (T,) [s], ``y`` (T, n).

    Raises
    ------
    PrimitiveError
        Naming ``file:line:column`` for a missing header, a first column that is not ``t``,
        a duplicate or missing channel, a row with the wrong number of cells, a cell that
        is not a number, a too long NaN run, time that does not increase, a single sample.
    """
    src = os.fspath(path)
    try:
        with open(src, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise PrimitiveError(f"{src}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise PrimitiveError(f"{src}: not a UTF-8 text file ({exc.reason} at byte {exc.start}); expected CSV") from None
    # keep the physical line numbers; skip blank lines and '#' comments
    lines = [(i + 1, r) for i, r in enumerate(rows) if r and not (len(r) == 1 and not r[0].strip()) and not r[0].lstrip().startswith("#")]
    if not lines:
        raise PrimitiveError(f"{src}:1: empty file; expected a header row 't,<channel>,...'")
    hline, header = lines[0]
    header = [h.strip() for h in header]
    if header[0] != "t":
        raise PrimitiveError(f"{src}:{hline}:1: first header cell is {header[0]!r}; expected 't' (time [s])")
    names = header[1:]
    if not names:
        raise PrimitiveError(f"{src}:{hline}: header has only 't'; expected at least one channel column")
    for k, name in enumerate(names):
        if not name:
            raise PrimitiveError(f"{src}:{hline}:{k + 2}: empty column name; expected a channel name")
        if name in names[:k]:
            raise PrimitiveError(f"{src}:{hline}:{k + 2}: duplicate column {name!r}")
    if channels is not None:
        missing = [c for c in channels if c not in names]
        if missing:
            raise PrimitiveError(f"{src}:{hline}: missing column(s) {', '.join(map(repr, missing))}; the header has {', '.join(names)}")
    body = lines[1:]
    if not body:
        raise PrimitiveError(f"{src}:{hline}: header only, no samples; expected at least {MIN_DEMO_SAMPLES} rows")
    width = len(header)
    data = np.empty((len(body), width))
    for r, (lineno, row) in enumerate(body):
        if len(row) != width:
            raise PrimitiveError(
                f"{src}:{lineno}: {len(row)} cell(s); expected {width} ({', '.join(header)})"
                + (f": column {header[len(row)]!r} is missing" if len(row) < width else "")
            )
        for c, cell in enumerate(row):
            s = cell.strip()
            if s == "" or s.lower() in ("nan", "na", "null"):
                if c == 0:
                    raise PrimitiveError(f"{src}:{lineno}:1: missing time; expected a number [s]")
                data[r, c] = np.nan
                continue
            try:
                data[r, c] = float(s)
            except ValueError:
                raise PrimitiveError(f"{src}:{lineno}:{c + 1}: column {header[c]!r}: {cell!r} is not a number") from None
            if not np.isfinite(data[r, c]):
                raise PrimitiveError(f"{src}:{lineno}:{c + 1}: column {header[c]!r}: {cell!r}; expected a finite number")
    t, y = data[:, 0], data[:, 1:]
    line_of = lambda i: body[i][0]  # noqa: E731 - sample index -> file line
    if t.shape[0] < MIN_DEMO_SAMPLES:
        raise PrimitiveError(f"{src}:{line_of(0)}: a single sample; a demonstration needs at least {MIN_DEMO_SAMPLES} rows")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0))
        raise PrimitiveError(
            f"{src}:{line_of(i + 1)}:1: time {float(t[i + 1])!r} after {float(t[i])!r} (line {line_of(i)}); expected strictly increasing t [s]"
        )
    notes: list[str] = []
    if not np.isfinite(y).all():
        y, notes = _fill_gaps(t, y, names, max_gap, src, line_of)
    demo = Demonstration(t, y, tuple(names), src, notes)
    return demo.select(channels) if channels is not None else demo


def read_npz(path, channels=None, *, max_gap: int = 0) -> Demonstration:
    """Read an NPZ demonstration: arrays ``t`` (T,) [s] and ``y`` (T, n), optional ``names`` (n,).

    Without ``names`` the channels are called ``y0, y1, ...``. ``channels`` and ``max_gap``
    as in :func:`read_csv` (sample indices instead of lines in the messages).
    """
    src = os.fspath(path)
    try:
        with np.load(src, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise PrimitiveError(f"{src}: cannot read as NPZ ({exc}); expected numpy.savez output with arrays t and y") from None
    for key in ("t", "y"):
        if key not in arrays:
            raise PrimitiveError(f"{src}: no array {key!r} (has {', '.join(sorted(arrays)) or 'none'}); expected arrays 't' (T,) and 'y' (T, n)")
    t = np.asarray(arrays["t"], dtype=float)
    y = np.asarray(arrays["y"], dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if "names" in arrays:
        names = tuple(str(n) for n in np.atleast_1d(arrays["names"]).tolist())
        if y.ndim == 2 and len(names) != y.shape[1]:
            raise PrimitiveError(f"{src}: 'names' has {len(names)} entries but 'y' has {y.shape[1]} columns")
    else:
        names = tuple(f"y{j}" for j in range(y.shape[1] if y.ndim == 2 else 0))
    if y.ndim == 2 and t.ndim == 1 and y.shape[0] == t.shape[0] and np.isfinite(t).all() and not np.isfinite(y).all():
        y, notes = _fill_gaps(t, y, names, max_gap, src, lambda i: f"sample {i}")
    else:
        notes = []
    demo = Demonstration(t, y, names, src, notes)
    return demo.select(channels) if channels is not None else demo


def read_demonstration(path, channels=None, *, max_gap: int = 0) -> Demonstration:
    """:func:`read_csv` or :func:`read_npz` by file suffix (``.csv``, ``.npz``).

    MCAP logs are read by :func:`motorik.runtime.io.log.demo_mcap.read_mcap_demonstration`.
    """
    src = os.fspath(path)
    ext = os.path.splitext(src)[1].lower()
    if ext == ".csv":
        return read_csv(src, channels, max_gap=max_gap)
    if ext == ".npz":
        return read_npz(src, channels, max_gap=max_gap)
    raise PrimitiveError(f"{src}: unknown demonstration format {ext or '(no suffix)'!r}; expected .csv or .npz (or .mcap via the runtime)")
