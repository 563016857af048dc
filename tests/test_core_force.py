"""The compiled core computes every primitive kind the Python reference does: the force laws
(hybrid 4.37-4.40, push, impedance 4.32-4.33) closed on the sensor wrench, the passive
null-space law, scene skills, and the arrival values the guards read.

Each case runs the same skill twice in its DART world, once with ``core="reference"`` (the
Python oracle: `ForcePrimitive`, `PassivePostureLaw`, `BoundPrimitive.arrival`) and once with
``core="compiled"``, and compares every tick: command, state, mode, errors, the force each
law measured and commanded, and the snapshot's goal distance, goal angle and speed, within
``1e-10 (1 + |x|)``. The shipped pressing skills run through their contact phase (the law
active for some hundred ticks with the surface pushing back); none runs on the reference path.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime import RuntimeConfig
from motorik.runtime.control import compiled as compiled_core
from motorik.runtime.learning.world_runtime import make_runtime
from motorik.tasks import load_skill, loads_skill

pytestmark = pytest.mark.skipif(not compiled_core.available(), reason=f"compiled core not built: {compiled_core.import_error()}")

SKILLS = os.path.join(os.path.dirname(__file__), "..", "skills")
TOL = 1e-10


def shipped(name: str) -> str:
    return os.path.join(SKILLS, f"{name}.yaml")


def impedance_wipe() -> str:
    """wipe_table.yaml with the impedance law (4.32-4.33) in place of the hybrid one."""
    with open(shipped("wipe_table")) as f:
        text = f.read()
    old = "force: {law: hybrid, sensor: hand, normal: [0, 0, 1], target: 10, gain: 5}"
    assert old in text
    return text.replace(old, "force: {law: impedance, sensor: hand, normal: [0, 0, 1], target: 10, mass: 10}")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _run(skill_factory, robot, core, ticks, until_label=None, after=0, **config):
    """Ticks of one path: per tick (record, {name: (force_meas, force_cmd)}, arrival dicts)."""
    rt = make_runtime(skill_factory(), robot, config=RuntimeConfig(core=core, realtime=False, **config))
    assert rt.config.core == core
    out = []
    seen = None
    for k in range(ticks):
        rec = rt.tick()
        S = rt._active._snapshot
        forces = {n: (bp.force_meas, bp.force_cmd) for n, bp in rt._bound.items() if hasattr(bp, "law")}
        out.append((rec, forces, (dict(S.goal_dist), dict(S.goal_angle), dict(S.speeds))))
        if until_label is not None and seen is None and rec.label == until_label:
            seen = k
        if seen is not None and k - seen >= after:
            break
    return rt, out


def _close(x, y, what, k):
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    both_inf = np.isinf(x) & np.isinf(y) & (np.sign(x) == np.sign(y))
    with np.errstate(invalid="ignore"):  # inf − inf where both are +inf (no goal angle): equal
        err = np.where(both_inf, 0.0, np.abs(x - y))
    bound = TOL * (1.0 + np.where(np.isinf(x), 0.0, np.abs(x)))
    assert np.all(err <= bound), f"tick {k}: {what} differs by {float(err.max()):.3g}"
    return float(err.max())


def _compare(a, b):
    """Every tick of the two paths equal (see the module doc); the worst difference in u [N m]."""
    assert len(a) == len(b)
    worst = 0.0
    for k, ((ra, fa, sa), (rb, fb, sb)) in enumerate(zip(a, b)):
        assert ra.label == rb.label and ra.fault == rb.fault == "" and ra.limits == rb.limits, k
        worst = max(worst, _close(ra.u, rb.u, "u", k))
        _close(ra.q, rb.q, "q", k)
        _close(ra.qd, rb.qd, "qd", k)
        assert ra.errors.keys() == rb.errors.keys(), k
        for n in ra.errors:
            _close(ra.errors[n], rb.errors[n], f"error of {n}", k)
        assert fa.keys() == fb.keys()
        for n in fa:
            _close(fa[n], fb[n], f"force_meas/force_cmd of {n}", k)
        for what, da, db in zip(("goal_dist", "goal_angle", "speed"), sa, sb):
            assert da.keys() == db.keys(), (k, what)
            for n in da:
                _close(da[n], db[n], f"{what} of {n}", k)
    return worst


def _pair(skill_factory, robot, ticks, **kw):
    rt_ref, a = _run(skill_factory, robot, "reference", ticks, **kw)
    rt_cmp, b = _run(skill_factory, robot, "compiled", ticks, **kw)
    assert rt_ref._active.compiled is None
    assert rt_cmp._active.compiled is not None and rt_cmp.reference_reason == ""
    return a, b


@pytest.mark.parametrize("name, law, mode", [("wipe_table", "hybrid", "wipe"), ("tumble_box", "push", "push")])
def test_shipped_pressing_skills_equal_the_reference_through_contact(panda, name, law, mode):
    a, b = _pair(lambda: load_skill(shipped(name)), panda, 6000, until_label=mode, after=400)
    assert a[-1][0].label == mode  # the force law ran its 400 ticks
    _compare(a, b)
    prim = "wipe" if name == "wipe_table" else "push"
    pressed = [f[prim][0] for r, f, _ in a if r.label == mode]
    assert max(pressed) > 1.0, f"{law}: the surface never pushed back (max {max(pressed):.3g} N)"


def test_the_impedance_law_equals_the_reference_through_contact(panda):
    a, b = _pair(lambda: loads_skill(impedance_wipe()), panda, 6000, until_label="wipe", after=400)
    assert a[-1][0].label == "wipe"
    _compare(a, b)
    assert max(f["wipe"][0] for r, f, _ in a if r.label == "wipe") > 1.0


@pytest.mark.parametrize("metric", ("I", "M^-1"))
@pytest.mark.parametrize("case", ("ORIENTATION_RESET", "RHYTHMIC"))
def test_the_passive_null_space_law_equals_the_reference(panda, metric, case):
    """Skills with fewer task rows (6, 5) than joints (7): the null space the law projects onto is not empty."""
    import test_core_tick

    text = getattr(test_core_tick, case)
    a, b = _pair(lambda: loads_skill(text), panda, 450, metric=metric, null_space="passive", limits=False,
                 phase_stop_gain=50.0)
    _compare(a, b)


@pytest.mark.parametrize("name", sorted(f[:-5] for f in os.listdir(SKILLS) if f.endswith(".yaml")))
def test_no_shipped_skill_runs_on_the_reference_path(panda, name):
    skill = load_skill(shipped(name))
    robot = panda if skill.robot == "panda" else load_robot(skill.robot)
    rt = make_runtime(skill, robot, config=RuntimeConfig(realtime=False))
    rt.tick()
    assert rt.config.core == "compiled" and rt._active.compiled is not None, rt.reference_reason
    assert rt.reference_reason == ""


def test_passive_with_the_core_says_nothing_of_the_reference_path(panda):
    events = []
    rt = make_runtime(load_skill(shipped("reach")), panda, config=RuntimeConfig(realtime=False, null_space="passive"),
                      on_event=lambda t, k, m: events.append((k, m)))
    rt.tick()
    assert rt._active.compiled is not None and rt.reference_reason == ""
    assert not [m for k, m in events if k == "core"]
    # a deliberate reference config still says why
    rt = make_runtime(load_skill(shipped("reach")), panda, config=RuntimeConfig(realtime=False, core="reference"))
    assert rt._active.compiled is None and math.isfinite(rt.tick().u.sum())
