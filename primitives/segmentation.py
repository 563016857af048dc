"""Segmenting a demonstration into discrete and rhythmic primitives (proposal 2.3.1.2).

The proposal outlines four cues without an algorithm; this module keeps a boundary only
where the data need one:

1. *Rests.* A rest is a stretch of at least ``min_rest`` seconds whose speed ``|v|`` (norm
   over channels) stays below a threshold derived from the noise: ``rest_noise`` times the
   smoother's posterior standard deviation of the speed (a speed that small cannot be told
   from zero), floored at ``rest_floor`` of the robust peak speed (a real hand at rest drifts
   more than the sensor's noise). Each rest between two movements is a boundary, at its
   middle. A rhythmic reversal (v = 0 for an instant) is no rest: it lasts no time.
2. *Co-articulation: model selection.* Within a movement between rests the candidates are the
   local minima of the speed (where ``d|v|/dt`` crosses zero, the tangential acceleration of
   the proposal; a bounce is one too). A candidate is kept only where the data need it: one
   primitive fitted to the union of its two neighbouring segments misses the reproduction
   tolerance (:mod:`.stroke_model`: a DMP of ``capacity`` basis functions, tolerance
   ``tolerance`` of the movement's spread plus the smoothed position's own error), and, among
   such candidates, its calibrated probability of being a boundary, a logistic function of
   that evidence, of the depth of the speed dip and of an acceleration impulse at it (a
   primitive's velocity is continuous: a sudden change of velocity is a hand-over), is at
   least :data:`KEEP_PROBABILITY`. Candidates are tested shallowest dip first, so a dip inside
   a stroke is tested while its neighbours are still short (one primitive bridges them) and a
   junction between strokes once its neighbours have grown to the strokes; passes repeat
   until none is dropped. Speed dips inside a stroke, which human movement always has, are
   bridged and vanish; every tested candidate is kept in :attr:`Segmentation.candidates` with
   its features.
3. *Discrete vs rhythmic* by evidence: a stretch is rhythmic when its velocity, shifted by
   one period ``P`` (within ``period_range``), matches itself with a normalised
   autocorrelation of at least ``periodicity`` over at least ``min_cycles`` full periods of
   overlap (so the stretch lasts at least ``min_cycles + 1`` periods). A single stroke, even
   a wavy one (a W is two "periods" of a zig-zag), is discrete.
4. *Rhythmic changes.* In a rhythmic stretch the extrema of the dominant (first principal)
   direction give a sequence of amplitudes and half-periods; a binary segmentation splits it
   where the mean log amplitude or log half-period changes by more than ``log(1 + change)``
   (boundary at the extremum between the old and the new behaviour).
5. *Superposition.* The dominant Fourier terms (``harmonics`` multiples of the part's base
   frequency) are fitted jointly with a slow cubic-spline trend and subtracted; what remains,
   the trend, is the discrete movement under the rhythm. A part whose trend moves more than
   ``superimposed`` times the oscillation amplitude is flagged ``superimposed``.

Every boundary carries its raw ``evidence`` (rests: ``log(duration / min_rest)``;
co-articulation: ``log(rmse / eps)`` of the bridging primitive; rhythmic changes: the change
score over its threshold) and a ``confidence`` in [0, 1], a logistic function of the
evidence (co-articulation: of the three features above) whose coefficients
(:data:`CALIBRATION`) were fitted on evaluation data
(``bench/segment.py --calibrate``: real handwriting strokes, the shapes not used for the
reported scores) so that a boundary of confidence ``c`` is right about ``c`` of the time;
the benchmark reports the reliability table and the expected calibration error. Segments
shorter than ``min_duration`` are merged across their least confident boundary.

Positions, velocities and accelerations come from the Kalman/RTS smoother
(:mod:`.smoothing`) unless given. Non-uniform samples are interpolated to a uniform grid at
the median spacing for the analysis; boundaries are reported in the original times.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BSpline
from scipy.signal import find_peaks

from .demo_io import check_demonstration
from .errors import PrimitiveError
from .smoothing import Smoothed, measurement_noise, smooth
from .stroke_model import StrokeModel

__all__ = ["Boundary", "Segment", "Segmentation", "segment", "MIN_SEGMENT_SAMPLES", "CALIBRATION"]

MIN_SEGMENT_SAMPLES = 10  # fewer samples cannot be segmented (nor fitted)
_FLAT_NOISE = 10.0  # a channel whose range is below this many noise sigmas does not move
_IMPULSE_WINDOW = 0.1  # [s] half-width around a speed minimum searched for an acceleration impulse

# confidences are logistic functions of the evidence, fitted by `bench/segment.py --calibrate`
# (logistic regression of "the boundary is within the tolerance of a true one") over real
# handwriting sequences of the calibration shapes and synthetic strokes; the benchmark reports
# the calibration on the other shapes (ECE 0.12 there: co-articulation boundaries of the
# scored shapes are right less often than on the calibration shapes, so over-confident)
# a needed co-articulation candidate (one primitive misses the union) is kept when its
# calibrated probability says it is more likely right than not
KEEP_PROBABILITY = 0.5
CALIBRATION: dict[str, tuple[float, ...]] = {
    # (a, b) on the evidence log(duration / min_rest); every calibration rest was right: b is
    # the log-odds of that rate with one pseudo-failure (76 of 77)
    "rest": (0.0, 4.331),
    # (w0, w_evidence, w_depth, w_impulse) on Candidate.features
    "coarticulation": (-2.713, 1.115, -2.215, 1.228),
}


@dataclass
class Boundary:
    """A boundary between two segments.

    Attributes
    ----------
    t : float
        Time [s].
    index : int
        Sample index into the demonstration (nearest sample to ``t``).
    confidence : float
        In [0, 1], calibrated (module docstring).
    cause : str
        ``"rest"`` (the speed stays at the noise floor), ``"coarticulation"`` (no rest, but
        no single primitive reproduces both sides), ``"amplitude"`` or ``"frequency"`` (a
        rhythmic change).
    evidence : float
        The raw score the confidence is calibrated from (module docstring).
    """

    t: float
    index: int
    confidence: float
    cause: str
    evidence: float = float("nan")


@dataclass
class Candidate:
    """A speed minimum tested as a co-articulation boundary (module docstring, cue 2).

    Attributes
    ----------
    t : float
        Time [s].
    features : dict
        ``evidence`` (``log(rmse / eps)`` of one primitive over the union of its neighbouring
        segments when last tested), ``depth`` (log of the minimum's speed over the lower of
        its two neighbouring speed peaks), ``impulse`` (log of the largest acceleration within
        ``_IMPULSE_WINDOW`` over the movement's robust peak acceleration).
    confidence : float
        The calibrated probability that a boundary is there.
    kept : bool
    """

    t: float
    features: dict
    confidence: float
    kept: bool


@dataclass
class Segment:
    """One primitive's stretch of the demonstration, samples ``i0 .. i1`` inclusive.

    Attributes
    ----------
    start, end : float
        ``t[i0]``, ``t[i1]`` [s].
    i0, i1 : int
        First and last sample (inclusive); consecutive segments share their boundary sample.
    kind : str
        ``"discrete"`` or ``"rhythmic"``.
    confidence : float
        Confidence of the boundary at ``start`` (1.0 for the first segment).
    period : float or None
        Rhythmic: base period [s].
    periodicity : float
        Autocorrelation peak of the velocity at ``period`` (0 for discrete segments).
    superimposed : bool
        Rhythmic: a discrete movement runs underneath (see ``trend``).
    m0, m1 : int
        The moving extent: first and last sample inside ``i0 .. i1`` that is not at rest (the
        segment minus the halves of the rests around it).
    trend : ndarray (i1 - i0 + 1, n) or None
        Rhythmic: the slow part left after subtracting the dominant Fourier terms [unit].
    """

    start: float
    end: float
    i0: int
    i1: int
    kind: str
    confidence: float = 1.0
    period: float | None = None
    periodicity: float = 0.0
    superimposed: bool = False
    trend: np.ndarray | None = field(default=None, repr=False)
    m0: int = -1
    m1: int = -1
    onset: float = float("nan")
    offset: float = float("nan")
    y_offset: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.m0 < 0:
            self.m0, self.m1 = self.i0, self.i1
        if not np.isfinite(self.onset):
            self.onset, self.offset = self.start, self.end

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass
class Segmentation:
    """Result of :func:`segment`.

    Attributes
    ----------
    t : ndarray (T,)
        Sample times [s] of the demonstration.
    y, yd, ydd : ndarray (T, n)
        Smoothed positions, velocities, accelerations used.
    segments : list of Segment
        In time order, covering ``t[0] .. t[-1]``; empty when ``reason`` is set.
    boundaries : list of Boundary
        Interior boundaries (between consecutive segments).
    reason : str or None
        Why there are no segments (e.g. a flat signal); None otherwise.
    noise_std : ndarray (n,)
        Measurement noise used [unit].
    candidates : list of Candidate
        Every co-articulation candidate that was tested, kept or not, with its features:
        why a boundary is there, or is not.
    """

    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray
    segments: list[Segment]
    boundaries: list[Boundary]
    reason: str | None = None
    noise_std: np.ndarray | None = None
    candidates: list["Candidate"] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.segments)

    def table(self) -> list[dict]:
        """One dict per segment: start, end [s], kind, confidence (of its start boundary)."""
        return [
            {"start": float(s.start), "end": float(s.end), "kind": s.kind, "confidence": float(s.confidence)}
            for s in self.segments
        ]


# ----------------------------------------------------------------------------- helpers


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))


def _close_gaps(mask: np.ndarray, max_gap: int) -> np.ndarray:
    """Fill False gaps of at most ``max_gap`` samples lying between two True runs."""
    out = mask.copy()
    runs = _runs(~mask)
    for a, b in runs:
        if a > 0 and b < mask.size - 1 and b - a + 1 <= max_gap:
            out[a : b + 1] = True
    return out


def _periodicity(v: np.ndarray, dt: float, lag_min: float, lag_max: float) -> tuple[float, float]:
    """(peak, lag [s]) of the normalised autocorrelation of the (T, n) velocity.

    Normalised per lag by the energies of the two overlapping parts, so a peak of 1 is an
    exact repetition. The first local maximum within 80 % of the highest one in
    ``[lag_min, lag_max]`` is taken (the base period, not a multiple). (0, nan) when there is
    no interior maximum.
    """
    T = v.shape[0]
    x = v - v.mean(axis=0)
    L0 = max(1, int(np.floor(lag_min / dt)))
    L1 = min(T - 2, int(np.ceil(lag_max / dt)))
    if L1 <= L0 + 1:
        return 0.0, float("nan")
    nfft = 1 << int(np.ceil(np.log2(2 * T)))
    spec = np.fft.rfft(x, nfft, axis=0)
    ac = np.fft.irfft((spec * spec.conj()).real, nfft, axis=0)[:T].sum(axis=1)
    e = np.concatenate([[0.0], np.cumsum((x * x).sum(axis=1))])
    lags = np.arange(T)
    head = e[T - lags]  # energy of x[0 : T - L]
    tail = e[T] - e[lags]  # energy of x[L : T]
    acn = ac / np.sqrt(np.maximum(head * tail, 1e-300))
    seg = acn[L0 - 1 : L1 + 2]
    inner = np.flatnonzero((seg[1:-1] > seg[:-2]) & (seg[1:-1] >= seg[2:])) + 1
    if inner.size == 0:
        return 0.0, float("nan")
    vals = seg[inner]
    if vals.max() <= 0.0:
        return 0.0, float("nan")
    k = inner[np.flatnonzero(vals >= 0.8 * vals.max())[0]]
    y0, y1, y2 = seg[k - 1], seg[k], seg[k + 1]
    den = y0 - 2.0 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float(y1), float((L0 - 1 + k + shift) * dt)


def _rhythmic_score(v: np.ndarray, dt: float, period_range, min_cycles: float) -> tuple[float, float]:
    """(periodicity, period [s]) of a stretch of velocity (T, n); periodicity 0 when it lasts
    fewer than ``min_cycles`` periods or shows no repetition."""
    dur = (v.shape[0] - 1) * dt
    if v.shape[0] < MIN_SEGMENT_SAMPLES:
        return 0.0, float("nan")
    lag_max = min(period_range[1], dur / max(min_cycles, 1.0))
    score, per = _periodicity(v, dt, period_range[0], lag_max)
    if not np.isfinite(per) or dur < 0.95 * min_cycles * per:
        return 0.0, float("nan")
    return score, per


def _direction(x: np.ndarray) -> np.ndarray:
    """First principal direction (n,) of x (T, n)."""
    if x.shape[1] == 1:
        return np.ones(1)
    _, _, vt = np.linalg.svd(x - x.mean(axis=0), full_matrices=False)
    return vt[0]


def _dominant(x: np.ndarray) -> np.ndarray:
    """Projection (T,) of centred x (T, n) onto its first principal direction."""
    xc = x - x.mean(axis=0)
    if x.shape[1] == 1:
        return xc[:, 0]
    _, _, vt = np.linalg.svd(xc, full_matrices=False)
    return xc @ vt[0]


def _moving_mean(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over ``width`` samples (edges: the window shrinks inside)."""
    width = max(1, min(width, x.shape[0]))
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
    T = x.shape[0]
    lo = np.clip(np.arange(T) - width // 2, 0, T)
    hi = np.clip(lo + width, 0, T)
    lo = np.maximum(hi - width, 0)
    return (c[hi] - c[lo]) / (hi - lo)[(...,) + (None,) * (x.ndim - 1)]


def _extrema(p: np.ndarray, half: int) -> np.ndarray:
    """Indices of alternating significant extrema of the oscillation ``p`` (T,)."""
    rng = np.percentile(p, 95) - np.percentile(p, 5)
    prom = 0.25 * max(rng, 1e-300)
    dist = max(1, int(0.5 * half))
    mx, _ = find_peaks(p, prominence=prom, distance=dist)
    mn, _ = find_peaks(-p, prominence=prom, distance=dist)
    idx = np.concatenate([mx, mn])
    sign = np.concatenate([np.ones(mx.size), -np.ones(mn.size)])
    order = np.argsort(idx)
    idx, sign = idx[order], sign[order]
    keep_i, keep_s = [], []
    for i, s in zip(idx.tolist(), sign.tolist()):
        if keep_s and keep_s[-1] == s:  # two maxima in a row: keep the more extreme one
            if s * p[i] > s * p[keep_i[-1]]:
                keep_i[-1] = i
            continue
        keep_i.append(i)
        keep_s.append(s)
    return np.array(keep_i, dtype=int)


def _best_split(amp: np.ndarray, half: np.ndarray, min_side: int) -> tuple[int, float, str]:
    """Best split of the extremum sequence: (k, score, cause) with the boundary at extremum k.

    Left of extremum k: amplitudes ``amp[:k+1]``, half-periods ``half[:k]``; right:
    ``amp[k+1:]``, ``half[k:]``. Score: the larger change of mean log amplitude or mean log
    half-period.
    """
    la, lh = np.log(np.maximum(amp, 1e-300)), np.log(np.maximum(half, 1e-300))
    best = (-1, 0.0, "")
    for k in range(min_side, len(amp) - min_side):
        da = abs(la[: k + 1].mean() - la[k + 1 :].mean())
        dh = abs(lh[:k].mean() - lh[k:].mean()) if 0 < k < len(lh) else 0.0
        score, cause = (da, "amplitude") if da >= dh else (dh, "frequency")
        if score > best[1]:
            best = (k, score, cause)
    return best


def _fourier_trend(t: np.ndarray, y: np.ndarray, period: float, harmonics: int) -> np.ndarray:
    """Slow trend (T, n) of ``y`` after least-squares removal of ``harmonics`` Fourier terms.

    Joint fit of a cubic B-spline (knots ~1.5 periods apart, so it cannot follow the
    oscillation) and ``sum_k a_k cos(k w t) + b_k sin(k w t)``, ``w = 2 pi / period``; the
    spline part is returned.
    """
    T = t.size
    span = t[-1] - t[0]
    n_int = max(0, int(np.floor(span / (1.5 * period))) - 1)
    inner = np.linspace(t[0], t[-1], n_int + 2)
    knots = np.concatenate([[t[0]] * 3, inner, [t[-1]] * 3])
    B = BSpline.design_matrix(np.clip(t, t[0], t[-1]), knots, 3).toarray()
    w = 2.0 * np.pi / period
    k = np.arange(1, harmonics + 1)
    phase = np.outer(t - t[0], k * w)
    A = np.concatenate([B, np.cos(phase), np.sin(phase)], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return B @ coef[: B.shape[1]]


# ----------------------------------------------------------------------------- segment


def _logistic(cause: str, evidence: float) -> float:
    a, b = CALIBRATION[cause]
    z = a * evidence + b
    return float(1.0 / (1.0 + np.exp(-z))) if z > -700 else 0.0


def _coarticulation_probability(f: dict) -> float:
    """Calibrated probability (:data:`CALIBRATION`) of a co-articulation boundary."""
    w = CALIBRATION["coarticulation"]
    z = w[0] + w[1] * f["evidence"] + w[2] * f["depth"] + w[3] * f["impulse"]
    return float(1.0 / (1.0 + np.exp(-z))) if z > -700 else 0.0


def _select_coarticulation(model: StrokeModel, ma: int, mb: int, speed: np.ndarray, accel: np.ndarray,
                           min_len: int, dt: float) -> list[Candidate]:
    """Co-articulation candidates inside the movement ``ma .. mb`` (grid indices), kept or
    not (module docstring, cue 2); ``Candidate.t`` holds the grid index here.

    Each speed minimum is tested against the union of its current neighbouring segments: it
    is needed only when one primitive misses the union (evidence > 0), and then kept when its
    calibrated probability (evidence, depth of the dip, acceleration impulse) reaches
    :data:`KEEP_PROBABILITY`. Shallowest dips first; passes repeat until none is dropped.
    """
    s = speed[ma : mb + 1]
    if s.size < 3:
        return []
    mins, _ = find_peaks(-s, distance=max(1, min_len // 2))
    lo, hi = model.to_fit(ma), model.to_fit(mb)
    gap = max(2, model.to_fit(min_len))
    a_pk = max(float(np.percentile(accel[ma : mb + 1], 98)), 1e-300)
    half = max(1, int(round(_IMPULSE_WINDOW / dt)))
    feats: dict[int, dict] = {}  # fit-grid index -> features
    grid: dict[int, int] = {}
    for m in mins.tolist():
        k = model.to_fit(ma + m)
        if not (k - lo >= gap and hi - k >= gap) or k in feats:
            continue
        prev = mins[mins < m]
        nxt = mins[mins > m]
        left = s[(prev[-1] if prev.size else 0) : m + 1].max()
        right = s[m : (nxt[0] if nxt.size else s.size - 1) + 1].max()
        g = ma + m
        imp = float(accel[max(ma, g - half) : min(mb, g + half) + 1].max())
        feats[k] = {"depth": float(np.log(max(s[m], 1e-300) / max(min(left, right), 1e-300))),
                    "impulse": float(np.log(max(imp, 1e-300) / a_pk)), "evidence": 0.0}
        grid[k] = g
    cuts = sorted(feats)
    prob: dict[int, float] = {}

    def test(i: int) -> float:
        c = cuts[i]
        a = cuts[i - 1] if i > 0 else lo
        b = cuts[i + 1] if i + 1 < len(cuts) else hi
        feats[c]["evidence"] = model.evidence(a, b)
        # the data must need the boundary: one primitive does not reproduce the union
        needed = feats[c]["evidence"] > 0.0 and c - a >= gap and b - c >= gap
        prob[c] = _coarticulation_probability(feats[c]) if needed else 0.0
        return prob[c]

    changed = True
    while changed:
        changed = False
        for c in sorted(cuts, key=lambda x: -feats[x]["depth"]):
            i = cuts.index(c)
            if test(i) < KEEP_PROBABILITY:
                cuts.pop(i)
                changed = True
    for i in range(len(cuts)):  # final features and probabilities against the final neighbours
        test(i)
    kept = set(cuts)
    return [Candidate(float(grid[k]), dict(f), prob.get(k, 0.0), k in kept) for k, f in sorted(feats.items())]


def segment(
    t,
    y,
    *,
    yd=None,
    ydd=None,
    smoothed: Smoothed | None = None,
    min_duration: float = 0.15,
    min_rest: float = 0.1,
    rest_noise: float = 3.0,
    rest_floor: float = 0.01,
    capacity: int = 20,
    tolerance: float = 0.005,
    periodicity: float = 0.8,
    min_cycles: float = 2.0,
    period_range: tuple[float, float] = (0.15, 3.0),
    change: float = 0.2,
    harmonics: int = 3,
    superimposed: float = 0.3,
    smoother: str = "acceleration",
) -> Segmentation:
    """Segment a demonstration into discrete and rhythmic primitives (proposal 2.3.1.2).

    Parameters
    ----------
    t : array_like (T,)
        Sample times [s], strictly increasing.
    y : array_like (T, n) or (T,)
        Positions (noisy measurements are fine: they are smoothed).
    yd, ydd : array_like (T, n), optional
        Velocities [unit/s] and accelerations [unit/s^2] if known; then ``y`` is used as is.
    smoothed : Smoothed, optional
        A precomputed :func:`.smoothing.smooth` result of ``(t, y)``.
    min_duration : float
        Shortest segment [s]; shorter ones are merged across their least confident boundary.
    min_rest : float
        Shortest rest [s]: the speed must stay at the noise floor this long.
    rest_noise : float
        Rest threshold in posterior standard deviations of the speed.
    rest_floor : float
        Lower bound of the rest threshold as a fraction of the robust (98th percentile) peak
        speed.
    capacity : int
        Basis functions of one primitive in the model-selection test (:mod:`.stroke_model`).
    tolerance : float
        Reproduction tolerance of that test, relative to the stretch's spread.
    periodicity : float
        Normalised velocity autocorrelation at one period that makes a stretch rhythmic.
    min_cycles : float
        Full periods over which the repetition must be seen (the stretch lasts at least
        ``min_cycles + 1`` periods).
    period_range : (float, float)
        Periods considered [s].
    change : float
        Relative change of amplitude or frequency that splits a rhythmic stretch.
    harmonics : int
        Fourier terms subtracted to find a superimposed discrete movement.
    superimposed : float
        Trend range (relative to the oscillation amplitude) above which a rhythmic part is
        flagged ``superimposed``.
    smoother : {"acceleration", "jerk"}
        Model of the Kalman/RTS smoother.

    Returns
    -------
    Segmentation
        Segments covering the demonstration, interior boundaries with confidences; or no
        segments and a ``reason`` (a flat signal).

    Raises
    ------
    PrimitiveError
        Bad input: shapes, non-finite values, non-increasing time, too few samples.
    """
    t, y = check_demonstration(t, y, "segment")
    T, n = y.shape
    if T < MIN_SEGMENT_SAMPLES:
        raise PrimitiveError(f"segment: {T} samples; need at least {MIN_SEGMENT_SAMPLES} to segment a demonstration")
    # --- flat signal: a valid demonstration of nothing ---
    if smoothed is None and yd is None:
        sigma = np.sqrt(measurement_noise(y))
    else:
        sigma = np.zeros(n) if smoothed is None else smoothed.noise_std
    ptp = np.ptp(y, axis=0)
    if (ptp <= np.maximum(_FLAT_NOISE * sigma, 1e-9 * np.maximum(1.0, np.abs(y).max(axis=0)))).all():
        z = np.zeros_like(y)
        return Segmentation(t, y, z, z.copy(), [], [],
                            reason=f"flat signal: every channel's range ({', '.join(f'{p:.3g}' for p in ptp)}) is within "
                                   f"{_FLAT_NOISE:g} noise sigmas ({', '.join(f'{s:.3g}' for s in sigma)}); nothing moves",
                            noise_std=sigma)
    # --- kinematics ---
    if yd is not None or ydd is not None:
        if yd is None or ydd is None:
            raise PrimitiveError("segment: give both yd and ydd, or neither")
        _, ys_ = check_demonstration(t, yd, "segment yd")
        _, yss = check_demonstration(t, ydd, "segment ydd")
        if ys_.shape != y.shape or yss.shape != y.shape:
            raise PrimitiveError(f"segment: yd and ydd must have the shape of y {y.shape}, got {ys_.shape}, {yss.shape}")
        Y, V, A = y, ys_, yss
        v_std = np.broadcast_to(np.sqrt(measurement_noise(V)), V.shape)  # the given velocity's own noise
    else:
        if smoothed is None:
            smoothed = smooth(t, y, model=smoother)
        Y, V, A = smoothed.y, smoothed.yd, smoothed.ydd
        sigma = smoothed.noise_std
        v_std = smoothed.yd_std if smoothed.yd_std is not None else np.broadcast_to(np.sqrt(measurement_noise(V)), V.shape)
    # --- uniform grid for the analysis ---
    dt = float(np.median(np.diff(t)))
    uniform = bool(np.ptp(np.diff(t)) <= 1e-6 * dt)
    if uniform:
        tg, Yg, Vg, Ag, Sg = t, Y, V, A, np.asarray(v_std)
    else:
        tg = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt)) + 1)
        interp = lambda X: np.stack([np.interp(tg, t, c) for c in X.T], axis=1)  # noqa: E731
        Yg, Vg, Ag, Sg = interp(Y), interp(V), interp(A), interp(np.asarray(v_std))
    G = tg.size
    speed = np.linalg.norm(Vg, axis=1)
    accel = np.linalg.norm(Ag, axis=1)
    vpk = max(float(np.percentile(speed, 98)), 1e-300)
    min_len = max(2, int(round(min_duration / dt)))
    rest_len = max(2, int(round(min_rest / dt)))

    # 1. rests: the speed at the noise floor for at least min_rest
    v_thr = np.maximum(rest_noise * np.linalg.norm(Sg, axis=1), rest_floor * vpk)
    low = _close_gaps(speed < v_thr, max(1, rest_len // 4))  # a flicker of noise does not end a rest
    rest = np.zeros(G, dtype=bool)
    for a, b in _runs(low):
        if b - a + 1 >= rest_len:
            rest[a : b + 1] = True
    cuts: list[tuple[int, float, str, float]] = []  # (grid index, confidence, cause, evidence)
    ends_still = _FLAT_NOISE * sigma + 1e-12  # [unit] what the ends may drift without moving
    moving_before = np.concatenate([[0], np.cumsum(~rest)])  # non-rest samples before index i
    for a, b in _runs(rest):
        # the rest before the first and after the last movement is no boundary
        if moving_before[a] < min_len or moving_before[G] - moving_before[b + 1] < min_len:
            continue
        if (np.ptp(Yg[: a + 1], axis=0) <= ends_still).all() or (np.ptp(Yg[b:], axis=0) <= ends_still).all():
            continue
        evidence = float(np.log((b - a + 1) / rest_len))
        cuts.append(((a + b) // 2, _logistic("rest", evidence), "rest", evidence))
    # pieces between rest boundaries, with their moving extent
    edges = [0] + [c[0] for c in cuts] + [G - 1]
    pieces = []
    for a, b in zip(edges[:-1], edges[1:]):
        moving = np.flatnonzero(~rest[a : b + 1])
        if moving.size == 0:
            pieces.append((a, b, a, b))
        else:
            pieces.append((a, b, a + int(moving[0]), a + int(moving[-1])))

    # 2.-4. classify each piece; split discrete ones by model selection, rhythmic ones at changes
    # the floor of a reproduction error: the smoothed position's own error (the raw noise
    # when positions were given with their derivatives)
    y_err = sigma if smoothed is None or smoothed.y_std is None else np.median(smoothed.y_std, axis=0)
    model = StrokeModel(Yg, Vg, dt, capacity, tolerance, y_err)
    parts: list[dict] = []  # {"a", "b" (grid indices), "kind"}
    inner_cuts: list[tuple[int, float, str, float]] = []
    candidates: list[Candidate] = []
    for a, b, ma, mb in pieces:
        kind, per, score = "discrete", None, 0.0
        if mb - ma + 1 >= MIN_SEGMENT_SAMPLES:
            score, per = _rhythmic_score(Vg[ma : mb + 1], dt, period_range, min_cycles + 1.0)
            if score >= periodicity:
                kind = "rhythmic"
            else:
                # two rhythms of different frequency in one stretch: no single period fits the
                # whole, but each side of the change does (split tried at the speed minima;
                # the whole stretch is the evidence, so each side needs min_cycles periods)
                s = speed[ma : mb + 1]
                mins, _ = find_peaks(-s, distance=max(1, min_len // 2))
                best = (0.0, None)
                for m in mins:
                    l_sc, l_per = _rhythmic_score(Vg[ma : ma + m + 1], dt, period_range, min_cycles)
                    if l_sc < periodicity:
                        continue
                    r_sc, r_per = _rhythmic_score(Vg[ma + m : mb + 1], dt, period_range, min_cycles)
                    if min(l_sc, r_sc) > best[0]:
                        best = (min(l_sc, r_sc), min(l_per, r_per))
                if best[0] >= periodicity:
                    kind, score, per = "rhythmic", best[0], best[1]
        if kind == "discrete":
            parts.append({"a": a, "b": b, "kind": "discrete"})
            for c in _select_coarticulation(model, ma, mb, speed, accel, min_len, dt):
                g = int(c.t)
                if c.kept:
                    inner_cuts.append((g, c.confidence, "coarticulation", c.features["evidence"]))
                candidates.append(Candidate(float(tg[g]), c.features, c.confidence, c.kept))
            continue
        # rhythmic: extrema of the dominant oscillation, detrended over one period
        w = max(3, int(round(per / dt)))
        seg_y = Yg[ma : mb + 1]
        osc = seg_y - _moving_mean(seg_y, w)  # zero-phase: the extrema keep their times
        u = _direction(osc)
        ext = _extrema(osc @ u, w // 2)
        # amplitudes from the raw projection (the moving mean scales an oscillation of another
        # period), centred on the mean of the neighbouring extrema (removes a slow drift)
        pr = seg_y[ext] @ u if ext.size else np.zeros(0)
        amp_all = np.zeros(ext.size)
        if ext.size >= 2:
            nb = np.empty(ext.size)
            nb[1:-1] = 0.5 * (pr[:-2] + pr[2:])
            nb[0], nb[-1] = pr[1], pr[-2]
            amp_all = 0.5 * np.abs(pr - nb)  # = amplitude for a steady oscillation, ends included
        splits: list[tuple[int, float, str, float]] = []
        min_side = max(2, int(np.ceil(min_cycles)))  # extrema per side (about one cycle each)

        def _split(i0: int, i1: int) -> None:
            """Binary segmentation of extrema ext[i0 .. i1]."""
            e = ext[i0 : i1 + 1]
            if e.size < 2 * min_side + 1:
                return
            amp = amp_all[i0 : i1 + 1]
            half = np.diff(e).astype(float)
            k, sc, cause = _best_split(amp, half, min_side)
            thr = np.log1p(change)
            if k < 0 or sc < thr:
                return
            # not calibrated on recorded data (no recorded rhythms in the evaluation): the
            # confidence grows with the change over its threshold
            splits.append((ma + int(e[k]), float(1.0 - np.exp(-((sc / thr) ** 2))), cause, float(sc / thr)))
            _split(i0, i0 + k)
            _split(i0 + k, i1)

        if ext.size:
            _split(0, ext.size - 1)
        splits.sort()
        sub_edges = [a] + [s[0] for s in splits] + [b]
        for s0, s1 in zip(sub_edges[:-1], sub_edges[1:]):
            parts.append({"a": s0, "b": s1, "kind": "rhythmic"})
        inner_cuts.extend(splits)

    # assemble the cut list (rest cuts + inner cuts) and the kinds between them
    all_cuts = sorted(cuts + inner_cuts)

    def kinds_for(cut_idx: list[int]) -> list[str]:
        out = []
        bounds = [0] + cut_idx + [G - 1]
        for s0, s1 in zip(bounds[:-1], bounds[1:]):
            mid = (s0 + s1) // 2
            k = "discrete"
            for prt in parts:
                if prt["a"] <= mid <= prt["b"]:
                    k = prt["kind"]
                    break
            out.append(k)
        return out

    # minimum duration: repeatedly drop the less confident boundary of the shortest too-short segment
    while all_cuts:
        bounds = [0] + [c[0] for c in all_cuts] + [G - 1]
        lens = np.diff(bounds)
        j = int(np.argmin(lens))
        if lens[j] >= min_len:
            break
        cand = [i for i in (j - 1, j) if 0 <= i < len(all_cuts)]
        drop = min(cand, key=lambda i: all_cuts[i][1])
        all_cuts.pop(drop)

    # map grid indices back to samples and build segments
    cut_t = [float(tg[c[0]]) for c in all_cuts]
    cut_i = [int(np.clip(np.searchsorted(t, ct), 0, T - 1)) for ct in cut_t]
    for k, ct in enumerate(cut_t):  # nearest sample
        i = cut_i[k]
        if i > 0 and abs(t[i - 1] - ct) < abs(t[i] - ct):
            cut_i[k] = i - 1
    boundaries = [Boundary(float(t[i]), i, float(np.clip(c[1], 0.0, 1.0)), c[2], float(c[3]))
                  for i, c in zip(cut_i, all_cuts)]
    kinds = kinds_for([c[0] for c in all_cuts])
    seg_bounds = [0] + cut_i + [T - 1]
    rest_s = rest[np.clip(np.round((t - tg[0]) / dt).astype(int), 0, G - 1)]  # rest mask per sample
    segments: list[Segment] = []
    for k, (i0, i1) in enumerate(zip(seg_bounds[:-1], seg_bounds[1:])):
        conf = 1.0 if k == 0 else boundaries[k - 1].confidence
        moving = np.flatnonzero(~rest_s[i0 : i1 + 1])
        m0, m1 = (i0 + int(moving[0]), i0 + int(moving[-1])) if moving.size >= 2 else (i0, i1)
        sg = Segment(float(t[i0]), float(t[i1]), i0, i1, kinds[k], conf, m0=m0, m1=m1,
                     onset=float(t[m0]), offset=float(t[m1]), y_offset=Y[m1].copy())
        if sg.kind == "rhythmic":
            _describe_rhythm(sg, t, Y, V, dt, period_range, harmonics, superimposed)
        segments.append(sg)
    return Segmentation(t, Y, V, A, segments, boundaries, None, sigma, candidates)


def _describe_rhythm(sg: Segment, t, Y, V, dt, period_range, harmonics, superimposed) -> None:
    """Period, periodicity and the superimposed discrete trend of a rhythmic segment."""
    sl = slice(sg.i0, sg.i1 + 1)
    ts, ys, vs = t[sl], Y[sl], V[sl]
    score, per = _periodicity(vs, dt, period_range[0], min(period_range[1], (ts[-1] - ts[0]) / 1.5))
    if not np.isfinite(per):  # too short to see a repetition: it is no longer rhythmic
        sg.kind = "discrete"
        return
    sg.period, sg.periodicity = per, score
    trend = _fourier_trend(ts, ys, per, harmonics)
    osc_amp = np.percentile(np.abs(_dominant(ys - trend)), 95)
    # judged one period away from the ends: there the trend takes up the step from the rest
    # (at an extremum) to the oscillation's centre, which is no discrete movement
    inner = (ts >= ts[0] + per) & (ts <= ts[-1] - per)
    drift = float(np.linalg.norm(np.ptp(trend[inner], axis=0))) if inner.sum() > 2 else 0.0
    sg.superimposed = bool(drift > superimposed * 2.0 * max(osc_amp, 1e-300))
    sg.trend = trend
