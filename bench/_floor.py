"""The physical floor of a tick, shared by the benchmarks: Pinocchio's computeAllTerms on the
controller's model plus one raw ``world.step()`` of the skill's own DART world."""
from __future__ import annotations

import time

import numpy as np


def floor_times(model, sim, n: int) -> np.ndarray:
    """``n`` (computeAllTerms, world.step) pairs at the rest posture under gravity torque; (n,) [us]."""
    import pinocchio as pin

    q, qd = model.q_rest.copy(), np.zeros(model.nv)
    sim.set_state(q, qd)
    u = model.gravity(q)
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        pin.computeAllTerms(model.pin_model, model.data, q, qd)
        t1 = time.perf_counter_ns()
        sim.skeleton.setForces(u)
        t2 = time.perf_counter_ns()
        sim.world.step()
        t3 = time.perf_counter_ns()
        out[i] = (t1 - t0 + t3 - t2) / 1e3
    return out
