"""motorik.runtime: where skills meet robots.

The public face (DESIGN.md): `Runtime` (the tick loop), `gauss_solve` / `GaussSolver` and
the constraint types (`JointAttractor`, `FrameAttractor`, `Impedance`, `HybridForce`,
`ActuationMap`, `PostureLaw`), `Daemon` (one robot commanded over Zenoh), and the `motorik`
CLI (`motorik.runtime.cli`). `Daemon`, the bus and the logger are imported on first use:
they bring in Zenoh and MCAP, which the controller alone does not need.
"""
from .constraints import ActuationMap, Constraint, FrameAttractor, HybridForce, Impedance, JointAttractor, PostureLaw
from .gauss import ControlError, GaussSolution, GaussSolver, gauss_solve
from .runtime import Runtime, RuntimeConfig, RuntimeSetupError, TickRecord

_LAZY = {"Daemon": "daemon", "Bus": "bus", "open_session": "bus", "McapLogger": "mcap_log", "run_skill_file": "session_run"}

__all__ = [
    "ActuationMap", "Bus", "Constraint", "ControlError", "Daemon", "FrameAttractor", "GaussSolution", "GaussSolver",
    "HybridForce", "Impedance", "JointAttractor", "McapLogger", "PostureLaw", "Runtime", "RuntimeConfig",
    "RuntimeSetupError", "TickRecord", "gauss_solve", "open_session", "run_skill_file",
]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motorik.runtime' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f".{module}", __name__), name)
