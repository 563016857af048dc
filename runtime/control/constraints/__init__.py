"""Constraint builders: each returns ``(A, b)`` for ``A q̈ = b`` (4.3) from the model's cached terms.

One concept per module: ``JointAttractor`` (4.14-4.16), ``FrameAttractor`` (4.22-4.27),
``Impedance`` (4.32-4.33), ``HybridForce`` (4.37-4.40), ``ActuationMap`` (the map ``D`` of
4.18-4.21) and ``PostureLaw`` (the null-space law of Sec. 4.4).
"""
from .base import Constraint
from .frame_attractor import FrameAttractor
from .hybrid_force import HybridForce
from .impedance import Impedance
from .joint_attractor import JointAttractor
from .overactuated import ActuationMap
from .posture import PostureLaw

__all__ = ["ActuationMap", "Constraint", "FrameAttractor", "HybridForce", "Impedance", "JointAttractor", "PostureLaw"]
