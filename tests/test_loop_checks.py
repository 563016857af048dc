"""The loop's compiled per-tick checks against their references, and the dirty list of DMP parameters.

* ``_core.clamp_command`` (the plant's clamp and the command's finite check in one call) against
  `Simulation.step`'s numpy clamp; the runtime's command reaches DART clamped to the plant's
  own (changed) limits;
* ``_core.watch_state`` (the finite check and `LimitWatch` in one call) against the watch's
  rules on Python floats (`LimitWatch._state_py`), tick for tick;
* `TransformationSystem.watch_params`: a parameter set tells its watchers, a copy does not
  carry them, a watcher that is gone is forgotten; a goal set between ticks reaches the core.
"""
from __future__ import annotations

import copy
import gc
import os
import pickle

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP
from motorik.robots import load_robot
from motorik.runtime import Runtime, RuntimeConfig
from motorik.runtime.control import compiled as compiled_core
from motorik.runtime.loop import safety
from motorik.runtime.loop.safety import LimitWatch
from motorik.tasks import load_skill

ROOT = os.path.join(os.path.dirname(__file__), "..")
core = compiled_core._core
needs_core = pytest.mark.skipif(core is None, reason="compiled core not built")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@needs_core
def test_the_compiled_clamp_is_the_plants_clamp():
    """Seeded commands around the limits (and exactly at them): the same clamped values, mask and
    count as np.minimum(np.maximum(u, -tau), tau); NaN or inf anywhere: -1, the buffers untouched."""
    rng = np.random.default_rng(3)
    tau = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
    out, mask = np.zeros(7), np.zeros(7, dtype=bool)
    for _ in range(500):
        u = tau * rng.normal(0.0, 1.2, 7)
        u[rng.integers(7)] = tau[0] if rng.random() < 0.3 else u[0]  # on the bound itself: not clamped
        n = core.clamp_command(u, tau, out, mask)
        want = np.minimum(np.maximum(u, -tau), tau)
        assert np.array_equal(out, want)
        assert np.array_equal(mask, want != u) and n == int(np.count_nonzero(want != u))
    for bad in (np.nan, np.inf, -np.inf):
        u = np.zeros(7)
        u[5] = bad
        out[:] = 7.0
        assert core.clamp_command(u, tau, out, mask) == -1
        assert np.all(out == 7.0)
    with pytest.raises(TypeError):  # a buffer it cannot write in place is refused, not copied
        core.clamp_command(np.zeros(7), tau, np.zeros(7, dtype=np.float32), mask)


@needs_core
def test_the_runtimes_command_reaches_dart_clamped_to_the_plants_limits(panda):
    """The plant's limits lowered below what the reach commands: DART got the clipped command, the record keeps the solver's command and counts the clamped joints, and the
    plant's clamp_count counts the ticks (the compiled clamp uses the plant's tau_max of each tick):
    the state after each tick is that of a twin plant stepped through its own numpy clamp."""
    rt = Runtime(load_skill(os.path.join(ROOT, "skills", "reach.yaml")), panda, config=RuntimeConfig(realtime=False))
    assert rt._step_clamped is not None  # DART in this process takes the pre-clamped command
    rt.tick()
    tau = np.full(7, 2.0)
    rt.sim.tau_max = tau
    twin = panda.simulation(1e-3)  # steps the clipped command through the plant's own numpy clamp
    twin.tau_max = tau
    twin.set_state(*rt.sim.state())
    for k in range(5):
        r = rt.tick()
        mask = twin.step(r.u)
        assert np.array_equal(rt.sim.state()[0], twin.state()[0]) and np.array_equal(rt.sim.state()[1], twin.state()[1])
        assert r.clamped == int(np.count_nonzero(mask)) > 0
    assert rt.sim.clamp_count == twin.clamp_count == 5


def _walk(lim, seed, ticks=2000):
    """A seeded random walk that starts outside the box and drifts back, with speeds beyond the limit."""
    rng = np.random.default_rng(seed)
    q = np.where(rng.random(7) < 0.5, lim.q_upper + 0.05, lim.q_lower - 0.05)
    qd = np.zeros(7)
    yield q, qd
    for _ in range(ticks):
        q = q + rng.normal(0.0, 0.01, 7) - 0.002 * np.sign(q - 0.5 * (lim.q_upper + lim.q_lower))
        qd = 0.9 * qd + lim.qd_max * rng.normal(0.0, 0.25, 7)
        yield q, qd


@needs_core
def test_the_compiled_watch_follows_the_python_rules_tick_for_tick(panda):
    """Two watches over the same walks, one through the compiled call, one on Python floats: the
    same code every tick (every kind seen), the same allowed distances and over-limit counts; a
    state with a NaN is -1 and changes neither."""
    lim = Runtime(load_skill(os.path.join(ROOT, "skills", "reach.yaml")), panda).robot_limits
    seen = set()
    for seed in range(3):
        compiled, python = LimitWatch(lim), LimitWatch(lim)
        assert compiled._compiled is not None  # the compiled call is what state() makes
        walk = _walk(lim, seed)
        q, qd = next(walk)
        compiled.rebase(q)
        python.rebase(q)
        for q, qd in walk:
            a, b = compiled.state(q, qd), python._state_py(q, qd)
            assert a == b
            assert np.array_equal(compiled._allowed, python._allowed)
            assert np.array_equal(compiled._over_n, python._over_n)
            if a:
                assert compiled.message(a, q, qd) == python.message(b, q, qd)
            seen.add(0 if a == 0 else (1 if a <= 7 else 2))
        before = (compiled._allowed.copy(), compiled._over_n.copy())
        bad = qd.copy()
        bad[2] = np.nan
        assert compiled.state(q, bad) == -1
        assert np.array_equal(compiled._allowed, before[0]) and np.array_equal(compiled._over_n, before[1])
    assert seen == {0, 1, 2}, seen


def test_without_the_core_the_watch_runs_its_python_rules(panda, monkeypatch):
    """The fallback when the core is not built: the same codes as the compiled call (or as itself)."""
    lim = Runtime(load_skill(os.path.join(ROOT, "skills", "reach.yaml")), panda).robot_limits
    with_core = LimitWatch(lim)
    monkeypatch.setattr(safety, "_StateWatch", None)  # a watch made without the core
    without = LimitWatch(lim)
    assert with_core._compiled is not None and without._compiled is None
    walk = _walk(lim, 11, 500)
    q, qd = next(walk)
    with_core.rebase(q)
    without.rebase(q)
    codes = []
    for q, qd in walk:
        codes.append(with_core.state(q, qd))
    walk = _walk(lim, 11, 500)
    next(walk)
    assert [without.state(q, qd) for q, qd in walk] == codes
    assert without.state(np.full(7, np.inf), np.zeros(7)) == -1


def test_a_parameter_set_tells_its_watchers_and_a_copy_has_none():
    dmp = DiscreteDMP(n_dims=2, n_basis=5)
    changed = set()
    dmp.watch_params(changed, "reach")
    v = dmp.param_version
    dmp.g = [0.3, 0.1]
    assert changed == {"reach"} and dmp.param_version > v
    changed.clear()
    dmp.tau = 2.0
    assert changed == {"reach"}
    twin = dmp.copy()
    changed.clear()
    twin.g = [0.0, 0.0]
    assert changed == set()  # the copy's sets are its own
    for twin in (pickle.loads(pickle.dumps(dmp)), copy.deepcopy(dmp)):  # a watched DMP still pickles
        assert twin._watchers is None and np.array_equal(twin.g, dmp.g)
        twin.g = [0.0, 0.0]
        assert changed == set()
    other = set()
    dmp.watch_params(other, "again")
    del changed
    gc.collect()
    dmp.g = [0.2, 0.2]
    assert other == {"again"} and len(dmp._watchers) == 1  # the dead watcher is forgotten


@needs_core
def test_a_goal_set_between_ticks_reaches_the_core_through_the_dirty_list(panda):
    """reach's goal moved between two ticks: the compiled skill marks it (and only it), copies it
    at the next tick and the core's goal is the new one; the same run on the reference path
    computes the same commands (1e-10)."""
    def run(core_kind):
        rt = Runtime(load_skill(os.path.join(ROOT, "skills", "reach.yaml")), panda,
                     config=RuntimeConfig(realtime=False, core=core_kind))
        us = [rt.tick().u.copy() for _ in range(50)]
        name = next(iter(rt._active.bound))
        bp = rt._active.bound[name]
        new_goal = np.asarray(bp.dmp.g) + 0.05
        bp.dmp.g = new_goal
        if core_kind == "compiled":
            cs = rt._active.compiled[1]
            assert set(cs._changed) == {name}
        us += [rt.tick().u.copy() for _ in range(50)]
        if core_kind == "compiled":
            assert not cs._changed and np.allclose(cs.goals[cs.index[name]], new_goal, atol=1e-12)
        return np.array(us)

    np.testing.assert_allclose(run("compiled"), run("reference"), rtol=0, atol=1e-10 * 87.0)


@needs_core
def test_the_core_fills_the_guards_dicts_as_the_python_report_did(panda):
    """travelling_salesman through the compiled path (its primitives start and stop): after every
    tick the phases, done flags, errors and arrival the core wrote into the skill's and the
    snapshot's dicts and onto the bound primitives are exactly what `CompiledSkill.report` and the
    loop it replaced write from the core's arrays; a goal is a copy the next tick does not change."""
    from motorik.runtime.learning.world_runtime import make_runtime

    rt = make_runtime(load_skill(os.path.join(ROOT, "skills", "travelling_salesman.yaml")), panda,
                      config=RuntimeConfig(realtime=False))
    act = rt._active
    core = act.compiled[1]
    seen, kept = set(), None
    for k in range(3000):
        r = rt.tick()
        S = act._snapshot
        for n, _ in r.active:
            i = core.index[n]
            seen.add(n)
            assert act.phase[n] == core.phase.tolist()[i] and act._done[n] == core.done.tolist()[i]
            assert act.errors[n] == core.error.tolist()[i]
            bp = act.bound[n]
            assert np.array_equal(S.goals[n], core.goals[i]) and S.goals[n] is bp.goal
            assert S.goal_dist[n] == bp.goal_dist == core.goal_dist.tolist()[i]
            assert S.goal_angle[n] == bp.goal_angle == core.goal_angle.tolist()[i]
            assert S.speeds[n] == bp.speed == core.speed.tolist()[i]
            assert type(S.goal_dist[n]) is float and type(act._done[n]) is bool
        if kept is None and r.active:
            kept = (r.active[0][0], S.goals[r.active[0][0]], S.goals[r.active[0][0]].copy())
    assert len(seen) >= 3, seen
    name, goal, copy = kept
    assert np.array_equal(goal, copy) and not np.shares_memory(goal, core.goals[core.index[name]])
