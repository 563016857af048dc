"""Bounds on values that are finite but absurd: a skill within them cannot overflow the tick.

`input_limits` bounds what a skill costs to read; this module bounds what its numbers may
be. A duration of 1e300 s is a finite, positive number, yet squaring it in the spring's
generator overflowed inside the tick and took the daemon down (issue 24). Each bound is
far outside any real skill and inside what the tick's arithmetic survives; a value over
one is refused at load with a located error that names it
(``limit tasks.value_limits.GAIN_MAX = 1e+06``).

================  ==========  ================================================================
bound             value       what it bounds
================  ==========  ================================================================
DURATION_MIN/MAX  1e-3 / 1e6  [s] a discrete duration, a rhythmic period, a duration override
                              (the DMP's own bound: `primitives.validation`; also ``set tau``)
GAIN_MAX          1e6         [1/s², 1/s] attractor kp/kd; force-law gains and stiffness
AMPLITUDE_MAX     1e3         [m | rad] a rhythmic amplitude (a scale of a shape or weights)
WEIGHT_MIN/MAX    1e-6 / 1e6  a primitive's weight within its priority level
PRIORITY_MAX      1000        a primitive's priority level
MASS_MIN/MAX      1e-3 / 1e4  [kg] a force law's desired inertia
OBJECT_MASS_MAX   1e4         [kg] a scene object's mass
FORCE_MAX         1e3         [N] a force target
================  ==========  ================================================================
"""
from __future__ import annotations

from motorik.primitives.validation import DURATION_MAX, DURATION_MIN

__all__ = ["DURATION_MIN", "DURATION_MAX", "GAIN_MAX", "AMPLITUDE_MAX", "WEIGHT_MIN", "WEIGHT_MAX", "PRIORITY_MAX",
           "MASS_MIN", "MASS_MAX", "OBJECT_MASS_MAX", "FORCE_MAX", "named", "within"]

GAIN_MAX = 1e6
AMPLITUDE_MAX = 1e3
WEIGHT_MIN = 1e-6
WEIGHT_MAX = 1e6
PRIORITY_MAX = 1000
MASS_MIN = 1e-3
MASS_MAX = 1e4
OBJECT_MASS_MAX = 1e4
FORCE_MAX = 1e3


def named(name: str) -> str:
    """``"limit tasks.value_limits.NAME = value"``: how an error message names the bound."""
    return f"limit tasks.value_limits.{name} = {globals()[name]:g}"


def within(lo: str | None, hi: str, unit: str = "") -> str:
    """What a message says was expected: ``"in [1e-03, 1e+06] s (limit ...MIN = .., limit ...MAX = ..)"``."""
    g = globals()
    low = f"{g[lo]:g}" if lo else "0"
    names = ", ".join(named(n) for n in (lo, hi) if n)
    return f"in [{low}, {g[hi]:g}]{' ' + unit if unit else ''} ({names})"
