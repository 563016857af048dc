"""motorik.primitives: dynamic movement primitives (DMPs), imitation, the primitive library.

Which equations is this? (Full derivation and design notes: ``FORMULATION.md`` beside this
file; the proposal, section 2.3.2.)

Discrete DMP, per dimension, one phase shared by all dimensions::

    tau ds/dt   = -alpha_s s / (1 + c)                 s(0) = 1, c = coupling >= 0
    p           = -ln(s) / alpha_s                     normalised time; phase = min(p, 1)
    tau^2 y''   = K (u - y) - D tau y'                 K = alpha_z beta_z, D = alpha_z
    u(s)        = g + s (y0 - g) + s a w(p)            attractor point
    w(p)        = sum_j psi_j(p) theta_j / sum_j psi_j(p),   psi_j = exp(-h (p - c_j)^2)
    a           = (g - y0) / scale_reference           goal-scaled dimension
                = 1                                    fixed-amplitude dimension

Written with ``z = tau y'`` this is the Pastor et al. (2009) / Hoffmann et al. (2009) form
``tau z' = K (g - y) - D z - K (g - y0) s + K f(s)`` with ``f = s a w``: the ``-K (g - y0) s``
term removes the start-up jump of the spring, and the forcing term is *not* multiplied by
``(g - y0)`` (which would make goal == start movements unrepresentable and blow up the
weights of small displacements, a weakness of eqs. 2.7-2.9 / Ijspeert 2013). Instead each
dimension either scales its forcing term by ``(g - y0)`` relative to the demonstration's
displacement (a reach: moving the goal scales the shape exactly; moving it 90 % towards the
start shrinks the movement, including its overshoot, to 10 %), or keeps the demonstrated
amplitude (a loop or a returning stroke: the goal only shifts where it ends).
``DiscreteDMP.fit`` picks per dimension (``goal_scaling="auto"``).

* ``tau`` [s] is the nominal duration: uncoupled, the phase is ``t / tau`` and reaches 1 at
  ``t = tau``; ``s(tau) = exp(-alpha_s) = 0.01``. ``s -> 0`` and the critically damped spring
  guarantee convergence to ``g`` for any ``theta``.
* ``theta`` is in the units of the dimension (an offset of the attractor point); flat layout
  ``theta[d * n_basis + j]``.
* Coupling slows only the phase; with ``c -> inf`` the phase is held and ``y`` settles at
  the attractor point of the held phase.

Rhythmic DMP: ``dp/dt = 1 / (period (1 + c))`` (p in cycles), same spring with
``tau = period / (2 pi)``, ``u = g + amplitude * w(p)``, von Mises basis
``psi_j = exp(h (cos(2 pi (p - c_j)) - 1))``.

Integration (``step`` and ``rollout`` alike): phase exact; the linear spring integrated
exactly between ticks with the attractor point linearly interpolated (first-order hold),
via a cached matrix exponential. Stable for any ``dt``; ``rollout``/``rollout_batch`` run the
same discrete system (sparse basis product, then IIR filters along time), equal to repeated
``step`` to rounding.

Extra channels (proposal 1.2): ``channels={"position": 3, "force": 3, "stiffness": 3}``
marks dimensions; they are fitted and replayed the same way; ``dmp.channel_kinds`` and
``dmp.channels`` tell the runtime which are which.

Public API::

    DiscreteDMP(n_dims, n_basis=50, *, tau=1.0, y0=None, g=None, theta=None, ...)
    DiscreteDMP.fit(t, y, n_basis=50, yd=None, ydd=None, *, channels=None, goal_scaling="auto")
    RhythmicDMP(n_dims, n_basis=50, *, period=1.0, amplitude=1.0, g=None, ...)
    RhythmicDMP.fit(t, y, period=None, n_basis=50, ...)
    QuaternionDMP(n_basis=50, *, tau=1.0, q0=None, g=None, ...)   orientation on SO(3) (quaternion.py)
    QuaternionDMP.fit(t, q (T, 4)); dmp.step(dt) -> (q, omega, omega_dot)
    dmp.step(dt, coupling=None) -> (y, yd, ydd); dmp.reset(y0=None, yd0=None)
    dmp.rollout(dt=1e-3, duration=None) -> Rollout; dmp.rollout_batch(thetas=None, goals=None, ...)
    save_primitive(path, dmp); load_primitive(path)
    PrimitiveLibrary(directory): add, get, names, remove, match, add_if_novel
    PrimitiveError: the one error type of this package
"""

from .channels import KINDS as CHANNEL_KINDS
from .discrete import DiscreteDMP
from .errors import PrimitiveError
from .library import PrimitiveLibrary, normalised_shape, shape_distance
from .period import estimate_period
from .quaternion import OrientationRollout, QuaternionDMP, goal_chart, goal_chart_change, goal_chart_orientation
from .rhythmic import RhythmicDMP
from .rollout import Rollout
from .rotations import QuaternionWarning
from .serialization import FORMAT, VERSION, load_primitive, save_primitive

__all__ = [
    "CHANNEL_KINDS",
    "DiscreteDMP",
    "FORMAT",
    "OrientationRollout",
    "PrimitiveError",
    "PrimitiveLibrary",
    "QuaternionDMP",
    "QuaternionWarning",
    "RhythmicDMP",
    "Rollout",
    "VERSION",
    "estimate_period",
    "goal_chart",
    "goal_chart_change",
    "goal_chart_orientation",
    "load_primitive",
    "normalised_shape",
    "save_primitive",
    "shape_distance",
    # the demonstration parser (imported on first use: it pulls in scipy.signal/ndimage)
    "Demonstration",
    "Segmentation",
    "parse_demonstration",
    "read_demonstration",
    "segment",
    "smooth",
]

_LAZY = {
    "Demonstration": "demo_io", "read_demonstration": "demo_io",
    "Segmentation": "segmentation", "segment": "segmentation",
    "smooth": "smoothing", "parse_demonstration": "parse",
}


def __getattr__(name):
    # PEP 562: the parser's modules import scipy.signal/ndimage (~2 s); `import
    # motorik.primitives` in the runtime's tick path must not pay for them
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motorik.primitives' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f".{module}", __name__), name)
