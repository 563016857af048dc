"""Every shipped skill (``skills/*.yaml``) arrives: run on DART in fast mode, it completes
without a fault and ends within 1 mm (positions) / 5 mrad (orientations) of its goals.

"Its goals" are checked two ways, from the final joint positions by forward kinematics (not
from what the runtime reports about itself):

* every frame primitive still active at the end is at its DMP's current goal;
* every joint primitive still active at the end and not below a task (a posture in a task's
  null space) is at its goal;
* the hand is at the goal the skill is written for (the table `AIMS`, which must name every
  shipped skill, so a new skill cannot slip past this test; None for a skill whose end is a
  posture, e.g. the T-ball's follow-through, or a point relative to where contact happened).

Skills with a scene run in their world (`make_runtime`), as ``motorik run`` runs them.

Joint-space postures in the null space of a task (priority below it) cannot reach their
goals exactly and are not held to the tolerance.
"""
import glob
import os

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime import Runtime
from motorik.runtime.learning.world_runtime import make_runtime
from motorik.runtime.control.so3 import exp3, log3
from motorik.runtime.loop.config import RuntimeConfig
from motorik.tasks import FrameSpace, load_skill

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = sorted(glob.glob(os.path.join(ROOT, "skills", "*.yaml")))
POSITION_TOL = 1e-3  # [m]
ANGLE_TOL = 5e-3  # [rad]

# skill -> (frame, constant naming the point the skill is meant to end at)
AIMS = {
    "reach": ("panda_hand", "goal"),
    "reach_fr3": ("hand_tcp", "goal"),  # the FR3's reach (also run through franky-sim: test_franka_plant.py)
    "fork_join": ("panda_hand", "target"),
    "travelling_salesman": ("panda_hand", "d"),
    "tball": None,  # joint space: the follow-through posture
    "wipe_table": None,  # the lift's goal is 0.1 m above where the wiping ended
    "tumble_box": None,  # the withdrawal is relative to where the push ended
}


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


_ROBOTS: dict = {}


def robot_of(path):
    """The robot the skill file names (loaded once per module)."""
    name = load_skill(path).robot
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


def test_every_shipped_skill_is_in_the_table():
    names = {os.path.splitext(os.path.basename(p))[0] for p in SHIPPED}
    assert names == set(AIMS), "add the new skill's aim to AIMS"


def run_to_completion(path, robot):
    skill = load_skill(path)
    events = []
    rt = make_runtime(skill, robot, config=RuntimeConfig(realtime=False),
                      on_event=lambda t, kind, msg: events.append((t, kind, msg)))
    last = None

    def keep(r):
        nonlocal last
        last = r

    rt.on_record = keep
    rt.run(30.0, until_done=True)
    q, _ = rt.sim.state()
    return skill, rt, last, np.array(q), events


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: os.path.basename(p))
def test_shipped_skill_ends_at_its_goals(path):
    robot = robot_of(path)
    skill, rt, last, q, events = run_to_completion(path, robot)
    assert not rt.fault and last is not None and last.done, (rt.fault, last and last.label)
    model = robot.model
    model.compute(q, np.zeros_like(q))
    checked = 0
    top = min((skill.primitives[n].priority for n, _ in last.active), default=0)
    for name, _ in last.active:
        spec = skill.primitives[name]
        if not isinstance(spec.space, FrameSpace):
            if spec.priority == top:  # a joint task (not a posture below one)
                j = np.asarray(spec.space.indices, dtype=int)
                miss = np.abs(np.asarray(spec.dmp.g, dtype=float) - q[j]).max()
                assert miss < ANGLE_TOL, f"{name}: {miss * 1e3:.2f} mrad from its goal"
                checked += 1
            continue
        g = np.asarray(spec.dmp.g, dtype=float)
        frame = spec.space.frame
        if spec.space.position:
            miss = np.linalg.norm(g[:3] - model.position(frame))
            assert miss < POSITION_TOL, f"{name}: {miss * 1e3:.3f} mm from its goal"
            checked += 1
        if spec.space.orientation:
            r = g[3:] if spec.space.position else g
            angle = np.linalg.norm(log3(exp3(r) @ model.rotation(frame).T))
            assert angle < ANGLE_TOL, f"{name}: {angle * 1e3:.2f} mrad from its goal orientation"
            checked += 1
    assert checked, "no primitive checked at the end"
    if AIMS[skill.name] is not None:
        frame, goal = AIMS[skill.name]
        miss = np.linalg.norm(model.position(frame) - skill.constants[goal])
        assert miss < POSITION_TOL, f"{skill.name}: the hand ends {miss * 1e3:.3f} mm from '{goal}'"
    # every switch was reported as an event with the guard that fired
    switches = [m for _, kind, m in events if kind == "transition"]
    assert switches and switches[0].startswith("start:")
    assert all(" when " in m for m in switches)


def test_transitions_are_events_in_the_log_and_its_log_panel_channel(tmp_path):
    import json

    from motorik.runtime.io.log.mcap_log import read_messages
    from motorik.runtime.service.run_session import run_skill_file

    log = tmp_path / "fj.mcap"
    summary = run_skill_file(os.path.join(ROOT, "skills", "fork_join.yaml"), fast=True, bus=False, log_path=str(log))
    assert summary.done
    msgs = list(read_messages(log))
    events = [json.loads(m.data) for m in msgs if m.topic == "motorik/panda/events"]
    switches = [e["message"] for e in events if e["kind"] == "transition"]
    assert [s.split(":")[0] for s in switches] == ["start", "fork", "join"]
    assert switches[1].startswith("fork: ready -> reaching+posing when true (t=")
    assert switches[2].startswith("join: reaching+posing -> holding when done('reach') and done('posture') (t=")
    lines = [json.loads(m.data)["message"] for m in msgs if m.topic == "motorik/panda/log"]
    assert sum(line.startswith("[transition] ") for line in lines) == 3  # a Foxglove Log panel lists them


def test_the_state_records_phase_runs_from_0_to_1_as_its_schema_says(panda):
    import json

    from motorik.runtime.io.wire.schemas import STATE, StateEncoder, schema_bytes

    doc = json.loads(schema_bytes(STATE))
    assert "0 at its start -> 1 at its end" in doc["properties"]["active"]["items"]["properties"]["phase"]["description"]
    skill = load_skill(os.path.join(ROOT, "skills", "reach.yaml"))
    enc, phases = StateEncoder(), []

    def record(r):
        state = json.loads(enc.encode(r.t, r.label, r.active, r.q, r.qd, r.u, r.errors, r.damping, r.clamped, r.overruns))
        phases.extend(a["phase"] for a in state["active"] if a["name"] == "reach")

    Runtime(skill, panda, config=RuntimeConfig(realtime=False), on_record=record).run(1.5, until_done=False)
    assert phases[0] < 0.01 and phases[-1] > 0.5 and np.all(np.diff(phases) >= 0)
