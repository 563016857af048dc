"""motorik.runtime: where skills meet robots.

The public face (DESIGN.md): `Runtime` (the tick loop), `gauss_solve` / `GaussSolver` and
the constraint types (`JointAttractor`, `FrameAttractor`, `Impedance`, `HybridForce`,
`ActuationMap`, `PostureLaw`), `Daemon` (one robot commanded over Zenoh), and the `motorik`
CLI (`motorik.runtime.cli`). `Daemon`, the bus and the logger are imported on first use:
they bring in Zenoh and MCAP, which the controller alone does not need.
"""
from .control.constraints import ActuationMap, Constraint, FrameAttractor, HybridForce, Impedance, JointAttractor, PostureLaw
from .control.errors import ControlError, RuntimeSetupError
from .control.gauss import GaussSolution, GaussSolver, gauss_solve
from .loop.config import RuntimeConfig
from .loop.record import TickRecord
from .loop.tick import Runtime

_LAZY = {"Daemon": "service.daemon", "Bus": "io.bus", "open_session": "io.session", "call": "io.rpc",
         "McapLogger": "io.mcap_log", "run_skill_file": "service.run_session", "resimulate": "service.resim"}

__all__ = [
    "ActuationMap", "Bus", "Constraint", "call", "resimulate", "ControlError", "Daemon", "FrameAttractor", "GaussSolution", "GaussSolver",
    "HybridForce", "Impedance", "JointAttractor", "McapLogger", "PostureLaw", "Runtime", "RuntimeConfig",
    "RuntimeSetupError", "TickRecord", "gauss_solve", "open_session", "run_skill_file",
]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'motorik.runtime' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f".{module}", __name__), name)
