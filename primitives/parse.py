"""From a demonstration to a sequence of library primitives (proposal 1.2, 2.3.1.2).

"A human demonstration is parsed into separate motor primitives which are compared to
existing primitives in the motor primitive library; if they do not yet exist, they are added
to the library." Each segment of :func:`.segmentation.segment` is imitated by a DMP
(``DiscreteDMP.fit`` / ``RhythmicDMP.fit`` on the smoothed positions, velocities and
accelerations), matched against a :class:`PrimitiveLibrary` by shape (start, goal, amplitude
and duration do not count) and reused when within ``threshold``, else added.

The primitive used for the segment is the library's (reused or just added), set to the
segment: start ``y0``, goal ``g`` (a rhythm: its anchor) and duration ``tau`` (a rhythm: its
period). A superimposed rhythm (a discrete movement under an oscillation) contributes its two
components to the library (the rhythm fitted to the oscillation after subtracting the
Fourier trend, and the trend as a discrete primitive), while the segment itself is replayed
by one discrete primitive fitted to the whole segment: the task format superimposes
primitives of one space by a weighted average, not a sum (tasks/FORMAT.md, priorities).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .demo_io import Demonstration
from .discrete import DiscreteDMP
from .errors import PrimitiveError
from .library import PrimitiveLibrary, primitive_shape, shape_distance
from .rhythmic import RhythmicDMP
from .segmentation import Segment, Segmentation, segment

__all__ = ["ParsedSegment", "ParsedDemo", "parse_demonstration"]


@dataclass
class ParsedSegment:
    """One segment and the primitive that reproduces it.

    Attributes
    ----------
    name : str
        Library name of the primitive (reused or just added).
    segment : Segment
    dmp : DiscreteDMP | RhythmicDMP
        The primitive set to this segment (``y0``, ``g``, ``tau`` or ``period``).
    reused : bool
        True when an existing library primitive matched (nothing was added).
    distance : float
        Shape distance to the library primitive used (0 when just added).
    components : dict
        Superimposed rhythm only: ``{"rhythmic": (name, reused), "discrete": (name, reused)}``.
    """

    name: str
    segment: Segment
    dmp: object
    reused: bool
    distance: float = 0.0
    components: dict = field(default_factory=dict)

    def as_tuple(self):
        """(primitive name, segment, DMP, reused?)."""
        return self.name, self.segment, self.dmp, self.reused


@dataclass
class ParsedDemo:
    """Result of :func:`parse_demonstration`.

    Attributes
    ----------
    demo : Demonstration
    segmentation : Segmentation
    items : list of ParsedSegment
        In time order; empty when ``segmentation.reason`` is set.
    """

    demo: Demonstration
    segmentation: Segmentation
    items: list[ParsedSegment]

    @property
    def sequence(self) -> list[tuple]:
        """[(primitive name, segment, DMP, reused?), ...]."""
        return [it.as_tuple() for it in self.items]

    @property
    def reason(self) -> str | None:
        return self.segmentation.reason

    def boundaries_table(self) -> list[dict]:
        """``{"start", "end", "kind", "primitive", "confidence"}`` per segment (the CLI's JSON)."""
        return [
            {"start": float(it.segment.start), "end": float(it.segment.end), "kind": it.segment.kind,
             "primitive": it.name, "confidence": float(it.segment.confidence)}
            for it in self.items
        ]


def _n_basis_for(seg: Segment, per_second: float, lo: int, hi: int) -> int:
    return int(np.clip(round(per_second * seg.duration), lo, hi))


def _fit_discrete(t, y, yd, ydd, n_basis: int) -> DiscreteDMP:
    return DiscreteDMP.fit(t, y, n_basis=n_basis, yd=yd, ydd=ydd)


def _set_to(dmp, seg: Segment, y: np.ndarray, yd: np.ndarray, anchor=None):
    """The library primitive set to this segment's movement: start, goal/anchor, duration/period."""
    dmp = dmp.copy()
    if isinstance(dmp, RhythmicDMP):
        if seg.period is not None:
            dmp.period = float(seg.period)
        if anchor is not None:
            dmp.g = anchor
    else:
        dmp.y0 = y[seg.m0].copy()
        dmp.g = y[seg.m1].copy()
        dmp.tau = float(seg.offset - seg.onset)
    dmp.reset(y0=y[seg.m0].copy(), yd0=yd[seg.m0].copy())
    return dmp


def _cycle(dmp: RhythmicDMP) -> np.ndarray:
    """One cycle (100, n) of a rhythmic primitive past its start transient."""
    r = dmp.copy().rollout(dt=dmp.period / 100, duration=3 * dmp.period)
    return r.y[-101:-1]


def _reuse_or_add(library: PrimitiveLibrary, stem: str, dmp, threshold: float, seg: Segment, Y, V):
    """(name, primitive set to the segment, reused?, distance).

    Candidates are tried nearest first (the same distance as :meth:`PrimitiveLibrary.match`,
    among primitives of the same kind and size). One is reused when its shape is within
    ``threshold`` *and*, set to this
    segment (goal, duration; a rhythm: anchor, period and the amplitude ratio), it reproduces
    the segment's own fit to within 10 % of the movement's RMS (a rhythm's cycle: 15 %): the shape distance ignores
    per-dimension scales, which a rhythm's single amplitude (or a fixed-amplitude dimension of
    a discrete primitive) cannot follow.
    """
    rhythmic = isinstance(dmp, RhythmicDMP)
    query = primitive_shape(dmp)
    ranked = []
    for nm in library.names():  # every stored primitive of this kind and size, nearest first
        cand = library.get(nm)
        if isinstance(cand, type(dmp)) and cand.n_dims == dmp.n_dims:
            ranked.append((shape_distance(query, primitive_shape(cand)), nm, cand))
    ranked.sort(key=lambda r: r[0])
    for dist, best, cand in ranked:
        if dist > threshold:
            break
        if rhythmic:
            own, lib = _cycle(dmp), _cycle(cand)
            ratio = float(np.linalg.norm(np.ptp(own, axis=0)) / max(np.linalg.norm(np.ptp(lib, axis=0)), 1e-300))
            cand.amplitude = cand.amplitude * ratio
            used = _set_to(cand, seg, Y, V, anchor=dmp.g)
            a, b = _cycle(used), own
        else:
            used = _set_to(cand, seg, Y, V)
            a = used.copy().rollout(dt=used.tau / 200).y
            b = _set_to(dmp, seg, Y, V).rollout(dt=used.tau / 200).y
        scale = float(np.sqrt(((b - b.mean(axis=0)) ** 2).sum(axis=1).mean()))
        err = float(np.sqrt(((a - b) ** 2).sum(axis=1).mean()))
        # a rhythm's cycle is compared after a two-period transient from each one's own start
        # state, which leaves a few per cent of phase lag: 15 % there, 10 % for a stroke
        if err <= (0.15 if rhythmic else 0.1) * max(scale, 1e-300):
            return best, used, True, float(dist)
    name, added = library.add_if_novel(stem, dmp, 1e-12)  # a fresh name (stroke, stroke_2, ...)
    return name, _set_to(dmp if added else library.get(name), seg, Y, V, anchor=dmp.g if rhythmic else None), not added, 0.0


def parse_demonstration(demo: Demonstration, library: PrimitiveLibrary, threshold: float = 0.15, *,
                        segmentation: Segmentation | None = None, discrete_name: str = "stroke",
                        rhythmic_name: str = "rhythm", basis_per_second: float = 25.0,
                        **segment_options) -> ParsedDemo:
    """Segment ``demo``, fit a DMP per segment, reuse or extend ``library``.

    Parameters
    ----------
    demo : Demonstration
        ``t`` (T,) [s], ``y`` (T, n).
    library : PrimitiveLibrary
        Matched against and extended (files are written for novel primitives).
    threshold : float
        Shape distance (:meth:`PrimitiveLibrary.match`) at or below which a stored primitive
        is reused; 0.15 = 15 % of the movement's RMS.
    segmentation : Segmentation, optional
        A precomputed :func:`segment` result of ``demo``; else computed with ``segment_options``.
    discrete_name, rhythmic_name : str
        Name stems of added primitives (``stroke``, ``stroke_2``, ...).
    basis_per_second : float
        Basis functions per second of a discrete segment (clipped to 10..100); a rhythm uses 25
        per cycle.

    Returns
    -------
    ParsedDemo
        The sequence ``(primitive name, segment, DMP, reused?)``; empty with a reason for a
        demonstration that does not move.
    """
    if not isinstance(demo, Demonstration):
        raise PrimitiveError(f"parse_demonstration: expected a Demonstration, got {type(demo).__name__}")
    if not isinstance(library, PrimitiveLibrary):
        raise PrimitiveError(f"parse_demonstration: expected a PrimitiveLibrary, got {type(library).__name__}")
    seg = segmentation if segmentation is not None else segment(demo.t, demo.y, **segment_options)
    items: list[ParsedSegment] = []
    t, Y, V, A = seg.t, seg.y, seg.yd, seg.ydd
    for s in seg.segments:
        # the movement only: the halves of the rests around it are no part of the primitive's
        # shape (else a repeated stroke with other rests would not match)
        sl = slice(s.m0, s.m1 + 1)
        ts, ys, vs, as_ = t[sl], Y[sl], V[sl], A[sl]
        if s.kind == "rhythmic" and not s.superimposed:
            dmp = RhythmicDMP.fit(ts, ys, period=s.period, n_basis=25, yd=vs, ydd=as_)
            name, used, reused, dist = _reuse_or_add(library, rhythmic_name, dmp, threshold, s, Y, V)
            items.append(ParsedSegment(name, s, used, reused, dist))
            continue
        if s.kind == "rhythmic":  # superimposed: both components to the library, one carrier to replay
            trend = s.trend[s.m0 - s.i0 : s.m1 - s.i0 + 1]
            osc = ys - trend + trend.mean(axis=0)
            r_dmp = RhythmicDMP.fit(ts, osc, period=s.period, n_basis=25)
            r_name, _, r_reused, _ = _reuse_or_add(library, rhythmic_name, r_dmp, threshold, s, Y, V)
            d_dmp = DiscreteDMP.fit(ts, trend, n_basis=_n_basis_for(s, basis_per_second, 10, 100))
            d_name, _, d_reused, _ = _reuse_or_add(library, discrete_name, d_dmp, threshold, s, Y, V)
            cycles = (s.offset - s.onset) / s.period
            carrier = _fit_discrete(ts, ys, vs, as_, int(np.clip(round(30 * cycles + 10), 10, 400)))
            items.append(ParsedSegment(r_name, s, _set_to(carrier, s, Y, V), r_reused, 0.0,
                                       {"rhythmic": (r_name, r_reused), "discrete": (d_name, d_reused)}))
            continue
        dmp = _fit_discrete(ts, ys, vs, as_, _n_basis_for(s, basis_per_second, 10, 100))
        name, used, reused, dist = _reuse_or_add(library, discrete_name, dmp, threshold, s, Y, V)
        items.append(ParsedSegment(name, s, used, reused, dist))
    return ParsedDemo(demo, seg, items)
