"""`RayEpisodes`: the `Episodes` protocol on Ray (optional: ``pip install motorik[distributed]``).

The rollout is shipped to the cluster once (``ray.put``); every batch submits one task per
parameter vector with the same per-rollout seeds as `SerialEpisodes` and
`ProcessPoolEpisodes` (``SeedSequence([seed, batch_index]).spawn(B)``) and collects the
results in submission order, so a batch gives identical results on one core, in a process
pool or on a cluster. Algorithms see nothing of it: they only call ``evaluate``.

``address="local"`` starts a private Ray instance on this machine, on the loopback
interface only (``127.0.0.1``: every server of it listens there, see `_loopback_only`),
without the dashboard; any other string is the address of a running cluster
(``ray.init(address=...)``, opt-in off-host use). Tasks are the `chunk` of rollouts of one
worker, as in the process pool, to keep the scheduling cost per rollout small.
"""
from __future__ import annotations

import numpy as np

import os
import sys

from .episodes import SerialEpisodes, _check_thetas, _run_chunk
from .errors import LearnerError

__all__ = ["RayEpisodes"]


def _loopback_only() -> None:
    """Make a local Ray instance use 127.0.0.1 for every server it starts.

    Ray resolves ``_node_ip_address="127.0.0.1"`` to the machine's reachable address and binds
    its GCS, raylet and workers there; in its local-only mode (the one it uses on macOS and
    Windows, ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``) the node address is the loopback one.
    The variable is inherited by the processes Ray spawns; the constant is also set in an
    already imported ``ray`` (it is read when addresses are resolved)."""
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    constants = sys.modules.get("ray._private.ray_constants")
    if constants is not None:
        constants.ENABLE_RAY_CLUSTER = False


def _ray():
    try:
        import ray
    except ImportError:
        raise LearnerError("Ray is not installed: pip install 'motorik[distributed]' (or pip install ray)") from None
    return ray


class RayEpisodes(SerialEpisodes):
    """`SerialEpisodes` whose rollouts run as Ray tasks.

    Parameters
    ----------
    rollout : callable
        ``rollout(theta (P,), rng) -> float | History``; picklable.
    returns_only : bool
    seed : int
        Root of the per-rollout random streams (as `SerialEpisodes`).
    address : str
        ``"local"`` (a private instance on 127.0.0.1) or a cluster address.
    num_cpus : int, optional
        CPUs of a local instance (default: all).
    chunk : int, optional
        Rollouts per task (default: the batch split evenly over the cluster's CPUs).
    """

    def __init__(self, rollout, *, returns_only: bool, seed: int = 0, address: str = "local",
                 num_cpus: int | None = None, chunk: int | None = None):
        super().__init__(rollout, returns_only=returns_only, seed=seed)
        if not isinstance(address, str) or not address:
            raise LearnerError(f"RayEpisodes: address must be 'local' or a cluster address, got {address!r}")
        if chunk is not None and (not isinstance(chunk, int) or chunk < 1):
            raise LearnerError(f"RayEpisodes: chunk must be an integer >= 1, got {chunk!r}")
        if address == "local":
            _loopback_only()
        ray = _ray()
        self.address = address
        self._owns = False
        if not ray.is_initialized():
            if address == "local":
                ray.init(num_cpus=num_cpus, include_dashboard=False, _node_ip_address="127.0.0.1",
                         log_to_driver=False, configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
            self._owns = True
        self._cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.chunk = chunk
        self._task = ray.remote(_run_chunk)
        self._rollout_ref = ray.put(rollout)

    def evaluate(self, thetas):
        ray = _ray()
        thetas = _check_thetas(thetas)
        seeds = self._seeds(len(thetas))
        n_tasks = self._cpus if self.chunk is None else max(1, -(-len(thetas) // self.chunk))
        idx = [i for i in np.array_split(np.arange(len(thetas)), min(n_tasks, len(thetas))) if len(i)]
        refs = [self._task.remote(self._rollout_ref, thetas[i], [seeds[j] for j in i]) for i in idx]
        out = [x for chunk in ray.get(refs) for x in chunk]
        return self._pack(out)

    def close(self) -> None:
        """Shut down the Ray instance this object started (a cluster it joined stays up)."""
        ray = _ray()
        if self._owns and ray.is_initialized():
            ray.shutdown()
        self._owns = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __getstate__(self):
        raise LearnerError("RayEpisodes cannot be pickled: it holds a connection to a Ray cluster")
