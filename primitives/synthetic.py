"""Synthetic demonstrations with known boundaries: the parser's labelled test cases.

Shared by the tests (``tests/test_parser_*.py``) and the benchmark (``bench/segment.py``),
and usable by anyone who tunes :func:`.segmentation.segment` on their own: it lives in the
package (numpy only) so that the benchmark need not import from ``tests/``. Real recorded
strokes joined the same way come from :mod:`.handwriting`.

A demonstration is a list of *parts* on one time line:

* ``stroke``: a minimum-jerk movement by ``delta`` (n,) over ``duration`` [s]; the next part
  starts after a ``dwell`` [s] (rest) or, with a negative dwell, overlaps it
  (co-articulation: the two strokes' increments add up);
* ``rhythm``: an oscillation along ``direction`` made of half-cosine half-cycles between
  alternating extrema ``center +- amplitude``, starting from rest at the first extremum;
  ``changes`` switch amplitude and/or period at an extremum (the boundary convention: the
  last extremum of the old behaviour);
* ``superimposed``: a rhythm with a stroke running underneath (one rhythmic segment).

True boundaries: between two parts, the middle of the dwell (or of the overlap); inside a
rhythm, the switching extrema. Rests at both ends of the recording are not boundaries.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Normalised minimum-jerk position 10 s^3 - 15 s^4 + 6 s^5, clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass
class Synthetic:
    t: np.ndarray
    y: np.ndarray  # noisy (T, n)
    clean: np.ndarray  # noiseless (T, n)
    boundaries: list[float]
    segments: list[tuple[float, float, str]]  # (start, end, kind) between the true boundaries
    strokes: list[tuple[float, float, np.ndarray]] = field(default_factory=list)  # (start, end, delta)
    superimposed_drift: np.ndarray | None = None  # (T, n) the discrete part of a superimposed rhythm
    labels: list[str] = field(default_factory=list)  # what each stroke is (e.g. its LASA shape)
    # the same boundaries by another convention (handwriting: the middle of each overlap)
    alt_boundaries: list[float] = field(default_factory=list)
    # per boundary, the interval (start, end) [s] any point of which is a right answer (the
    # co-articulated overlap, where both primitives act); empty: the boundary times themselves
    windows: list[tuple[float, float]] = field(default_factory=list)


def half_cosine(s: np.ndarray) -> np.ndarray:
    """Half-cycle profile (1 - cos(pi s)) / 2, clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


class Builder:
    """Append parts; :meth:`build` samples them at ``rate`` [Hz] with Gaussian noise.

    Every part is a sum of increments ``delta * profile((t - a) / (b - a))`` (minimum-jerk for
    strokes, half-cosine for half-cycles), so parts can overlap (co-articulation, superposition).
    """

    def __init__(self, n: int, y0=None, lead: float = 0.3):
        self.n = n
        self.y0 = np.zeros(n) if y0 is None else np.asarray(y0, float)
        self.now = lead
        self.incs: list[tuple[float, float, np.ndarray, object]] = []
        self.strokes: list[tuple[float, float, np.ndarray]] = []
        self.drift: list[tuple[float, float, np.ndarray]] = []
        self.parts: list[tuple[float, float, str]] = []
        self.cuts: list[float] = []

    def _mark(self, start: float) -> None:
        if self.parts:
            self.cuts.append(0.5 * (self.parts[-1][1] + start))

    def stroke(self, delta, duration: float, dwell: float = 0.2) -> "Builder":
        delta = np.asarray(delta, float)
        start = self.now
        self._mark(start)
        self.incs.append((start, start + duration, delta, min_jerk))
        self.strokes.append((start, start + duration, delta))
        self.parts.append((start, start + duration, "discrete"))
        self.now = start + duration + dwell
        return self

    def rhythm(self, direction, amplitude: float, period: float, half_cycles: int, changes=(), dwell: float = 0.2,
               drift=None) -> "Builder":
        """``changes``: (after_half_cycles, amplitude, period) triples; ``drift``: (delta, t_from,
        t_to) relative to the rhythm's start, a superimposed stroke."""
        d = np.asarray(direction, float)
        d = d / np.linalg.norm(d)
        start = self.now
        self._mark(start)
        sched = {int(k): (a, p) for k, a, p in changes}
        tcur, amp, per = start, amplitude, period
        level = -amplitude  # relative to the centre: start from rest at the lower extremum
        sign = -1.0
        for h in range(half_cycles):
            if h in sched:
                amp, per = sched[h]
                self.cuts.append(tcur)  # the last extremum of the old behaviour
            sign = -sign
            nxt = sign * amp
            self.incs.append((tcur, tcur + per / 2.0, (nxt - level) * d, half_cosine))
            level = nxt
            tcur += per / 2.0
        if drift is not None:
            delta, a, b = drift
            delta = np.asarray(delta, float)
            self.incs.append((start + a, start + b, delta, min_jerk))
            self.drift.append((start + a, start + b, delta))
        self.parts.append((start, tcur, "rhythmic"))
        self.now = tcur + dwell
        return self

    def build(self, rate: float = 200.0, noise: float = 2e-3, seed: int = 0, tail: float = 0.3) -> Synthetic:
        end = self.parts[-1][1] + tail
        t = np.arange(0.0, end, 1.0 / rate)
        y = np.tile(self.y0, (t.size, 1))
        for a, b, delta, prof in self.incs:
            y += prof((t - a) / (b - a))[:, None] * delta
        drift = None
        if self.drift:
            drift = np.zeros_like(y)
            for a, b, delta in self.drift:
                drift += min_jerk((t - a) / (b - a))[:, None] * delta
        rng = np.random.default_rng(seed)
        noisy = y + rng.normal(0.0, noise, y.shape)
        bounds = sorted(self.cuts)
        edges = [0.0] + bounds + [float(t[-1])]
        segs = []
        for s0, s1 in zip(edges[:-1], edges[1:]):
            kind = max(self.parts, key=lambda p: min(p[1], s1) - max(p[0], s0))[2]
            segs.append((s0, s1, kind))
        return Synthetic(t, noisy, y, bounds, segs, list(self.strokes), drift)


def random_directions(rng, k: int, n: int) -> list[np.ndarray]:
    """k unit vectors in R^n, consecutive ones at least 60 degrees apart (distinct strokes)."""
    out: list[np.ndarray] = []
    while len(out) < k:
        d = rng.normal(size=n)
        d /= np.linalg.norm(d)
        if n > 1 and out and abs(float(d @ out[-1])) > 0.5:  # (one DOF: only the sign varies)
            continue
        out.append(d)
    return out


def multistroke(seed: int, n: int = 2, strokes: int = 5, coarticulation: float = 0.15, noise: float = 2e-3,
                repeat: bool = False) -> Synthetic:
    """Strokes with random directions, durations 0.5..0.9 s; junctions alternate rest (0.1..0.3 s)
    and overlap (up to ``coarticulation`` of the shorter stroke). ``repeat``: stroke 3 repeats stroke 1."""
    rng = np.random.default_rng(seed)
    dirs = random_directions(rng, strokes, n)
    durs = rng.uniform(0.5, 0.9, strokes)
    amps = rng.uniform(0.3, 0.7, strokes)
    if repeat and strokes >= 3:
        dirs[2], durs[2], amps[2] = dirs[0], durs[0], amps[0]
    b = Builder(n, y0=rng.uniform(-0.5, 0.5, n))
    for k in range(strokes):
        if k == strokes - 1:
            dwell = 0.0
        elif k % 2 == 0:
            dwell = float(rng.uniform(0.1, 0.3))
        else:
            dwell = -float(rng.uniform(0.0, coarticulation)) * min(durs[k], durs[k + 1])
        b.stroke(amps[k] * dirs[k], float(durs[k]), dwell=dwell)
    return b.build(noise=noise, seed=seed + 1000)


def mixed(seed: int, n: int = 2, noise: float = 2e-3) -> Synthetic:
    """stroke, rhythm (with an amplitude or frequency change), stroke, rhythm, stroke; rests between."""
    rng = np.random.default_rng(seed)
    dirs = random_directions(rng, 5, n)
    b = Builder(n, y0=rng.uniform(-0.5, 0.5, n))
    b.stroke(rng.uniform(0.3, 0.6) * dirs[0], float(rng.uniform(0.5, 0.8)), dwell=float(rng.uniform(0.15, 0.3)))
    per = float(rng.uniform(0.5, 0.8))
    amp = float(rng.uniform(0.15, 0.3))
    if rng.uniform() < 0.5:
        ch = [(6, amp * float(rng.choice([0.5, 1.8])), per)]  # amplitude change
    else:
        ch = [(6, amp, per * float(rng.choice([0.6, 1.6])))]  # frequency change
    b.rhythm(dirs[1], amp, per, 12, changes=ch, dwell=float(rng.uniform(0.15, 0.3)))
    b.stroke(rng.uniform(0.3, 0.6) * dirs[2], float(rng.uniform(0.5, 0.8)), dwell=float(rng.uniform(0.15, 0.3)))
    b.rhythm(dirs[3], float(rng.uniform(0.15, 0.3)), float(rng.uniform(0.4, 0.7)), 8, dwell=float(rng.uniform(0.15, 0.3)))
    b.stroke(rng.uniform(0.3, 0.6) * dirs[4], float(rng.uniform(0.5, 0.8)), dwell=0.0)
    return b.build(noise=noise, seed=seed + 2000)


def superimposed(seed: int, n: int = 2, noise: float = 2e-3) -> Synthetic:
    """One rhythm (8 cycles) with a discrete stroke underneath from cycle 2 to cycle 5."""
    rng = np.random.default_rng(seed)
    dirs = random_directions(rng, 2, n)
    per = float(rng.uniform(0.4, 0.6))
    amp = float(rng.uniform(0.15, 0.25))
    delta = float(rng.uniform(0.4, 0.6)) * dirs[1]
    b = Builder(n, y0=rng.uniform(-0.5, 0.5, n))
    b.rhythm(dirs[0], amp, per, 16, dwell=0.0, drift=(delta, 2 * per, 5 * per))
    return b.build(noise=noise, seed=seed + 3000)
