"""Kinds of the dimensions a primitive carries (proposal 1.2, 2.3.2: beyond kinematics).

A primitive's dimensions are all integrated the same way; ``channel_kinds`` tells the runtime
what each one means: ``"position"`` dimensions are kinematic set-points (joint or task
coordinates, with their velocities and accelerations), ``"force"`` are contact force/torque
targets, ``"stiffness"`` and ``"damping"`` are impedance gains to track.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from .errors import PrimitiveError

KINDS = ("position", "force", "stiffness", "damping")


def channel_kinds(n_dims: int, channels: Mapping[str, int] | Sequence[str] | None) -> tuple[str, ...]:
    """Per-dimension kinds, a tuple of length ``n_dims``.

    ``channels`` is ``None`` (all ``"position"``), a mapping kind -> number of consecutive
    dimensions in the given order (e.g. ``{"position": 3, "force": 3}``), or a sequence with
    one kind per dimension.
    """
    if channels is None:
        return ("position",) * n_dims
    if isinstance(channels, Mapping):
        kinds: list[str] = []
        for kind, k in channels.items():
            if isinstance(k, bool) or not isinstance(k, int) or k < 0:
                raise PrimitiveError(f"channels[{kind!r}]: expected a dimension count >= 0, got {k!r}")
            kinds += [kind] * k
    elif isinstance(channels, str):
        raise PrimitiveError(f"channels: expected a mapping or one kind per dimension, got the string {channels!r}")
    else:
        kinds = list(channels)
    for i, kind in enumerate(kinds):
        if kind not in KINDS:
            raise PrimitiveError(f"channels: unknown kind {kind!r} for dimension {i}; expected one of {KINDS}")
    if len(kinds) != n_dims:
        raise PrimitiveError(f"channels: describe {len(kinds)} dimensions, the primitive has {n_dims}")
    return tuple(kinds)


def channel_indices(kinds: Sequence[str]) -> dict[str, list[int]]:
    """Mapping kind -> dimension indices (only kinds present)."""
    out: dict[str, list[int]] = {}
    for i, k in enumerate(kinds):
        out.setdefault(k, []).append(i)
    return out
