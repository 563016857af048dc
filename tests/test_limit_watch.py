"""The measured state watched against the joint limits (issue 24 item 5): a violation is a
fault and a safe hold within 10 ms; a hold that cannot keep the limits (an unmodelled payload
beyond what the motors carry) closes the brakes. Real DART worlds and Pinocchio models.
"""
import os

import numpy as np
import pytest

from motorik.robots import SceneObject, load_robot
from motorik.runtime import Runtime
from motorik.runtime.learning.world_runtime import WorldRuntime
from motorik.runtime.loop.config import RuntimeConfig
from motorik.runtime.loop.safety import LimitWatch
from motorik.tasks import loads_skill

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


REACH = """
skill: reach
robot: panda
primitives:
  reach:
    frame: panda_hand
    discrete: {goal: [0.45, 0.2, 0.35], duration: 1.0}
automaton:
  start: reach
  modes:
    reach: {active: [reach], final: true}
"""


@pytest.fixture(scope="module")


def panda():
    return load_robot("panda")


@pytest.mark.parametrize("mass", [20.0, 100.0, 1e12])


def test_an_unmodelled_payload_faults_holds_and_brakes(panda, mass):
    """A payload in the plant that the controller's model does not know: the tick in which the
    measured velocity first leaves its limit is followed within 10 ms (the issue's target) by
    a limit fault and the safe hold; the hold cannot carry it, so the brakes close and the arm
    stays where it is, finite, with every commanded torque inside its limit."""
    tool = SceneObject("load", "box", size=(0.1, 0.1, 0.1), mass=mass, attach="panda_hand", position=(0.0, 0.0, 0.1))
    sim = panda.simulation(1e-3, scene=[tool])
    events, records = [], []
    rt = Runtime(loads_skill(REACH), panda, config=RuntimeConfig(core="reference"), sim=sim,
                 on_record=records.append, on_event=lambda t, k, m: events.append((t, k, m)))
    rt.run(1.5, until_done=False)
    lim = rt.robot_limits
    t = np.array([r.t for r in records])
    qd = np.array([r.qd for r in records])
    q = np.array([r.q for r in records])
    u = np.array([r.u for r in records])
    left = np.flatnonzero((np.abs(qd) > lim.qd_max).any(axis=1))
    assert left.size, "the payload should have carried a joint past its velocity limit"
    k_left = int(left[0])
    faulted = [k for k, r in enumerate(records) if r.fault.startswith("limit violation")]
    assert faulted and t[faulted[0]] - t[k_left] <= 0.010 + 1e-9, (t[k_left], faulted[:1])
    assert records[faulted[0]].label == "safe_hold"
    assert rt.braked and sim.braked and rt.fault.startswith("brakes engaged")
    k_brake = next(k for k, r in enumerate(records) if r.fault.startswith("brakes"))
    assert t[k_brake] - t[faulted[0]] <= rt.config.brake_after + 1e-9  # the hold ran away no longer than that
    assert np.isfinite(q).all() and np.isfinite(qd).all()
    assert np.abs(q[k_brake + 1:] - q[k_brake + 1]).max() <= 1e-12  # locked where it stopped
    assert np.all(np.abs(u) <= lim.tau_max + 1e-9)
    # positions never left the box by more than the watch's margin
    out = np.maximum(np.maximum(q - lim.q_upper, lim.q_lower - q), 0.0)
    assert out.max() <= rt.watch.q_margin
    assert [k for _, k, m in events if m.startswith("brakes engaged")] == ["fault"]
    rt.reset()  # a restart opens the brakes
    assert not sim.braked and not rt.fault


def test_a_modelled_reach_never_trips_the_watch(panda):
    """The controller's own model, no payload: the reach runs to done, and its measured state
    stays strictly inside the limits the watch checks (no false fault)."""
    records = []
    rt = Runtime(loads_skill(REACH), panda, config=RuntimeConfig(core="reference"), on_record=records.append)
    rt.run(3.0)
    assert records[-1].done and not rt.fault and not rt.braked


def test_the_limit_watch_lets_a_joint_come_back_but_not_go_further_out(panda):
    """Closed form on the watch: a start 0.05 rad beyond the upper limit is allowed while the
    joint comes back; once it is 0.02 rad out it may not go beyond 0.02 + margin again; a
    velocity at (1 + margin) of the limit minus a hair passes, plus a hair fails."""
    from motorik.runtime.control.limits import JointLimits

    lim, _ = JointLimits.for_robot(panda.model)
    w = LimitWatch(lim, q_margin=0.01, qd_margin=0.1)
    q = panda.model.q_rest.copy()
    zero = np.zeros(7)
    q[0] = lim.q_upper[0] + 0.05
    w.rebase(q)
    assert w.check(q, zero) == ""
    q[0] = lim.q_upper[0] + 0.059
    assert w.check(q, zero) == ""
    q[0] = lim.q_upper[0] + 0.02
    assert w.check(q, zero) == ""
    q[0] = lim.q_upper[0] + 0.029
    assert w.check(q, zero) == ""
    q[0] = lim.q_upper[0] + 0.031
    msg = w.check(q, zero)
    assert msg.startswith("panda_joint1 position") and "outside its limits" in msg
    q = panda.model.q_rest.copy()
    w.rebase(q)
    qd = zero.copy()
    qd[4] = 1.1 * lim.qd_max[4] * (1 - 1e-9)
    assert w.check(q, qd) == ""
    qd[4] = -1.1 * lim.qd_max[4] * (1 + 1e-9)
    assert w.check(q, qd).startswith("panda_joint5 velocity")


def test_a_force_target_beyond_the_torques_faults_within_10ms(panda):
    """The issue's 1e6 N wipe (which ran panda_joint7 9.65 rad/s over its limit) is refused at load
    now (tasks.value_limits.FORCE_MAX); the format's largest target, 1000 N, is still far beyond
    what the torques can press with: the tick after
    which a measured joint velocity first leaves its limit is followed within 10 ms by a limit
    fault and the safe hold, and the joints come to rest in it."""
    path = os.path.join(ROOT, "skills", "wipe_table.yaml")
    text = open(path, encoding="utf-8").read().replace("target: 10,", "target: 1000,")
    rt = WorldRuntime(loads_skill(text), panda)
    lim = rt.robot_limits
    first = faulted = None
    for _ in range(2500):
        r = rt.tick()
        if first is None and (np.abs(r.qd) > lim.qd_max).any():
            first = r.t
        if faulted is None and r.fault:
            faulted = r
    assert first is not None and faulted is not None, (first, rt.fault)
    assert faulted.fault.startswith("limit violation") and faulted.label == "safe_hold", faulted.fault
    assert faulted.t - first <= 0.010 + 1e-9, (first, faulted.t)
    assert np.abs(r.qd).max() < 0.05 and not rt.braked  # the hold brought it to rest: no brakes needed


class _NoBrakes:
    """A real DART plant that offers no brakes (a plant protocol without ``engage_brakes``)."""

    def __init__(self, sim):
        self._sim = sim

    def __getattr__(self, name):
        if name in ("engage_brakes", "release_brakes"):
            raise AttributeError(name)
        return getattr(self._sim, name)


def test_on_a_plant_without_brakes_a_hold_that_cannot_keep_the_limits_ends_the_run(panda):
    """The 100 kg unmodelled payload on a plant without brakes: the run returns early, ``ended``
    and the fault say why, and the hold's torques stayed inside their limits."""
    tool = SceneObject("load", "box", size=(0.1, 0.1, 0.1), mass=100.0, attach="panda_hand", position=(0.0, 0.0, 0.1))
    sim = _NoBrakes(panda.simulation(1e-3, scene=[tool]))
    records = []
    rt = Runtime(loads_skill(REACH), panda, config=RuntimeConfig(core="reference"), sim=sim, on_record=records.append)
    n = rt.run(1.5, until_done=False)
    assert n < 1500 and rt.ended.startswith("run ended") and "no brakes" in rt.fault, (n, rt.fault)
    assert not rt.braked
    u = np.array([r.u for r in records])
    assert np.all(np.abs(u) <= rt.robot_limits.tau_max + 1e-9)


class _NumpyWatch:
    """The watch's rules written out on numpy arrays (its first implementation): the oracle for
    `LimitWatch.check`, which runs them on Python floats for speed."""

    def __init__(self, w):
        self.w, self.allowed, self.over = w, w.allowed.copy(), np.zeros(len(w.names), dtype=int)

    def check(self, q, qd):
        w = self.w
        out = np.maximum(np.maximum(q - w.hi, w.lo - q), 0.0)
        speed = np.abs(qd)
        over = speed > w.qd_limit
        self.over = np.where(over, self.over + 1, 0)
        fast = (speed > w.qd_max) | (self.over >= w.grace)
        far = out > self.allowed
        text = ""
        if fast.any():
            i = int(np.flatnonzero(fast)[0])
            text = (f"{w.names[i]} velocity {qd[i]:.4g} rad/s beyond its limit ±{w.qd_limit[i]:.4g} "
                    + (f"(+{w.qd_margin:.0%})" if speed[i] > w.qd_max[i] else f"for {self.over[i]} ticks"))
        elif far.any():
            i = int(np.flatnonzero(far)[0])
            text = (f"{w.names[i]} position {q[i]:.4g} is {out[i]:.4g} outside its limits "
                    f"[{w.lo[i]:.4g}, {w.hi[i]:.4g}] (allowed: {self.allowed[i]:.4g})")
        self.allowed = np.minimum(self.allowed, out + w.q_margin)
        return text


def test_the_watch_follows_its_rules_tick_for_tick(panda):
    """Random walks that start outside the box and come back (the ratchet), with speeds that
    linger beyond the limit (the grace) and jump past the margin (seeded, 4 x 3000 ticks): the
    same verdict, message and allowed distances as the rules written out on numpy."""
    lim = Runtime(loads_skill(REACH), panda).robot_limits
    rng = np.random.default_rng(7)
    verdicts = {"velocity": 0, "for": 0, "position": 0}
    for walk in range(4):
        w = LimitWatch(lim)
        q = np.where(rng.random(7) < 0.5, lim.q_upper + 0.05, lim.q_lower - 0.05)  # outside, both sides
        w.rebase(q)
        oracle = _NumpyWatch(w)
        qd = np.zeros(7)
        for _ in range(3000):
            q = q + rng.normal(0.0, 0.01, 7) - 0.002 * np.sign(q - 0.5 * (lim.q_upper + lim.q_lower))  # drifts back in
            qd = 0.9 * qd + lim.qd_max * rng.normal(0.0, 0.25, 7)  # lingers beyond the limit, sometimes past the margin
            got, want = w.check(q, qd), oracle.check(q, qd)
            assert got == want
            np.testing.assert_array_equal(w.allowed, oracle.allowed)
            for kind in verdicts:
                verdicts[kind] += kind in got.split("(")[0] if kind != "for" else "ticks" in got
    assert min(verdicts.values()) > 10, verdicts  # every rule fired: the margin, the grace, the position ratchet
