"""The compiled core's tick does not allocate: 0 heap allocations per steady-state tick for
every primitive kind (joint, frame position / orientation / pose, weighted levels, resets,
rhythmic, stiffness/damping/force channels, active joint limits, a pose whose phase the limits
stretch while its orientation rows yield (issue 23), the passive null-space law, and the force
laws hybrid, push and impedance in contact).

The count comes from an allocation probe (tests/alloc_probe.c, compiled here) preloaded into
a subprocess: it counts every malloc/calloc/realloc/memalign there, and
``SkillCore.tick_counting_allocations`` switches it on around the core's tick only (the
pybind11 call and the Python around it allocate, the core must not). Every tick of each run
is counted; a steady-state tick is every tick but the first of the run, the first of each
mode and the first of each change in whether a joint limit binds (there the Gauss solver
sizes its per-level SVDs to the new stack's shape, once).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig

import pytest

from motorik.runtime.control import compiled as compiled_core

pytestmark = pytest.mark.skipif(not compiled_core.available(), reason=f"compiled core not built: {compiled_core.import_error()}")

HERE = os.path.dirname(os.path.abspath(__file__))

SCRIPT = r"""
import json, os, sys
sys.path.insert(0, HERE)
import numpy as np
from motorik.primitives import DiscreteDMP
from motorik.robots import load_robot
from motorik.runtime import RuntimeConfig
from motorik.runtime.learning.world_runtime import make_runtime
from motorik.tasks import SkillBuilder, load_skill, loads_skill
import test_core_tick as T
from test_core_force import impedance_wipe, shipped
from test_core_tick import channels_skill as channels
from test_limits import WHIRL
from test_time_scaling import turn_skill

robot = load_robot("panda")

def count(skill, ticks, until=None, after=0, q0=None, **config):
    rt = make_runtime(skill, robot, config=RuntimeConfig(core="compiled", realtime=False, **config), q0=q0)
    core = rt._active.compiled[1]
    counts = []
    def counted(idx, q, qd):
        flags, n = core.core.tick_counting_allocations(idx, q, qd)  # what tick_flags answers
        counts.append(n)
        return flags
    core._tick = counted
    labels, seen = [], None
    for k in range(ticks):
        r = rt.tick()
        assert not r.fault, r.fault
        labels.append(r.label + (" (limited)" if r.limits else ""))
        if until is not None and seen is None and r.label == until:
            seen = k
        if seen is not None and k - seen >= after:
            break
    return {"counts": counts, "labels": labels}

q0 = lambda seed: robot.model.q_rest + np.random.default_rng(seed).uniform(-0.3, 0.3, robot.model.nv)
out = {
    "pose": count(loads_skill(T.ONE_LEVEL), 300, q0=q0(1), limits=False),
    "position, orientation, weighted joints, resets": count(loads_skill(T.THREE_LEVELS), 400, q0=q0(2), limits=False,
                                                            phase_stop_gain=50.0),
    "orientation reset": count(loads_skill(T.ORIENTATION_RESET), 300, q0=q0(5), limits=False),
    "rhythmic": count(loads_skill(T.RHYTHMIC), 300, q0=q0(3), limits=False),
    "channels": count(channels(), 300, limits=False),
    "active limits": count(loads_skill(WHIRL), 800, q0=q0(4)),
    "stretched pose": count(loads_skill(turn_skill(robot, move=(0.0, 0.1, 0.0))), 700),
    "passive null space": count(loads_skill(T.THREE_LEVELS), 400, q0=q0(2), null_space="passive", metric="I"),
    "hybrid": count(load_skill(shipped("wipe_table")), 6000, until="wipe", after=300),
    "push": count(load_skill(shipped("tumble_box")), 6000, until="push", after=300),
    "impedance": count(loads_skill(impedance_wipe()), 6000, until="wipe", after=300),
}
print("RESULT " + json.dumps(out))
"""


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    """The allocation probe as a shared object (compiled with the C compiler Python was built with)."""
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    out = str(tmp_path_factory.mktemp("probe") / "alloc_probe.so")
    subprocess.run([cc, "-shared", "-fPIC", "-O2", os.path.join(HERE, "alloc_probe.c"), "-o", out], check=True)
    return out


@pytest.fixture(scope="module")
def counts(probe):
    env = dict(os.environ, LD_PRELOAD=probe, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", f"HERE = {HERE!r}\n" + SCRIPT], env=env, capture_output=True,
                          text=True, timeout=300, cwd=HERE)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def test_the_probe_counts_what_allocates(probe):
    """The probe is not blind: a NumPy array made between start and stop is counted."""
    script = ("import ctypes, numpy as np\n"
              "lib = ctypes.CDLL(None)\n"
              "lib.motorik_alloc_probe_stop.restype = ctypes.c_long\n"
              "lib.motorik_alloc_probe_start(); n0 = lib.motorik_alloc_probe_stop()\n"
              "lib.motorik_alloc_probe_start(); a = np.empty(100000); n1 = lib.motorik_alloc_probe_stop()\n"
              "print(n0, n1)\n")
    proc = subprocess.run([sys.executable, "-c", script], env=dict(os.environ, LD_PRELOAD=probe), capture_output=True,
                          text=True, timeout=60, check=True)
    n0, n1 = map(int, proc.stdout.split())
    assert n0 == 0 and n1 >= 1


KINDS = ("pose", "position, orientation, weighted joints, resets", "orientation reset", "rhythmic", "channels",
         "active limits", "stretched pose", "passive null space", "hybrid", "push", "impedance")


@pytest.mark.parametrize("kind", KINDS)
def test_a_steady_state_tick_does_not_allocate(counts, kind):
    run = counts[kind]
    c, labels = run["counts"], run["labels"]
    assert len(c) == len(labels) and len(c) > 250
    steady = [k for k in range(1, len(c)) if labels[k] == labels[k - 1]]
    assert len(steady) > 0.9 * len(c)
    allocating = [(k, labels[k], c[k]) for k in steady if c[k]]
    assert not allocating, f"{kind}: steady-state ticks (index, mode, allocations) that allocated: {allocating[:10]}"


def test_the_count_sees_the_first_ticks_allocations(counts):
    """The run's first tick sizes the solver's buffers: counted, so the zeros above are not blindness."""
    assert all(counts[k]["counts"][0] > 0 for k in KINDS)
