"""robots/contacts.py reads only what a step's readers use (names at once; points and forces,
the pairs and a sensor's link pose when first needed): the readings stay exactly those of
reading every contact in full after every step, and an I/O sink with nowhere to send encodes
nothing (runtime/io/scene_view.py)."""
import os

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.runtime import RuntimeConfig
from motorik.runtime.io import scene_view
from motorik.runtime.learning.world_runtime import WorldRuntime
from motorik.tasks import load_skill

SKILLS = os.path.join(os.path.dirname(__file__), "..", "skills")


def eager(sim):
    """Every contact of the last step read in full, as ContactReader did before it was lazy:
    ``(pairs, {sensor: true wrench})`` with each sensor's wrench summed in contact order about
    its link's origin (``getWorldTransform``), contacts inside its set cancelling."""
    reader = sim.contacts
    result = sim.world.getLastCollisionResult()
    rows = []
    for i in range(result.getNumContacts()):
        c = result.getContact(i)
        rows.append((reader._name_of(c.collisionObject1), reader._name_of(c.collisionObject2),
                     c.point.tolist(), c.force.tolist()))
    pairs = set()
    for a, b, _, _ in rows:
        pairs.add((a, b) if a < b else (b, a))
    singles = set()
    for a, b in list(pairs):
        singles |= {a, b}
        for g in reader._member_of.get(a, ()):
            if g != b and b not in reader.groups[g]:
                pairs.add((g, b) if g < b else (b, g))
                singles.add(g)
        for g in reader._member_of.get(b, ()):
            if g != a and a not in reader.groups[g]:
                pairs.add((g, a) if g < a else (a, g))
                singles.add(g)
    wrenches = {}
    for name, s in sim.sensors.items():
        out = np.zeros(6)
        if rows:
            px, py, pz = s.body.getWorldTransform().translation().tolist()
            fx = fy = fz = tx = ty = tz = 0.0
            for n1, n2, (x, y, z), (f0, f1, f2) in rows:
                sign = (n1 in s.measured) - (n2 in s.measured)
                if not sign:
                    continue
                f0, f1, f2 = sign * f0, sign * f1, sign * f2
                rx, ry, rz = x - px, y - py, z - pz
                fx, fy, fz = fx + f0, fy + f1, fz + f2
                tx += ry * f2 - rz * f1
                ty += rz * f0 - rx * f2
                tz += rx * f1 - ry * f0
            out[:] = (fx, fy, fz, tx, ty, tz)
        wrenches[name] = out
    return frozenset(pairs | singles), wrenches


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_lazy_contacts_read_exactly_what_eager_reading_gives(panda):
    """tumble_box, 2600 ticks: the box stands on the table throughout (4 points the hand's
    sensor does not feel) and the finger pushes it from t ~ 1.6 s on; at every tick the
    sensor's wrench and the contact pairs equal those of reading every contact in full."""
    rt = WorldRuntime(load_skill(os.path.join(SKILLS, "tumble_box.yaml")), panda, config=RuntimeConfig(realtime=False))
    sim = rt.sim
    felt = unfelt = 0
    for _ in range(2600):
        rt.tick()
        pairs, wrenches = eager(sim)
        assert sim.contacts.pairs == pairs
        for name, s in sim.sensors.items():
            np.testing.assert_array_equal(s.true_wrench, wrenches[name])
            if sim.contacts.count:
                if sim.contacts.involves(s.measured):
                    felt += 1
                else:
                    unfelt += 1
    assert felt > 100 and unfelt > 100  # both branches of the sensor's update ran


def test_an_idle_scene_sink_encodes_nothing(panda, monkeypatch, tmp_path):
    """Without a bus, a log or a live view the world's records are counted (tf_every keeps its
    phase), never encoded; with a log they are (the same records)."""
    encoded = []
    real = scene_view.encode_frame_transforms
    monkeypatch.setattr(scene_view, "encode_frame_transforms", lambda *a: encoded.append(a) or real(*a))
    skill = load_skill(os.path.join(SKILLS, "tumble_box.yaml"))
    records = []
    rt = WorldRuntime(skill, panda, config=RuntimeConfig(realtime=False), on_record=records.append)
    for _ in range(30):
        rt.tick()
    from motorik.runtime.control.scene_binding import robot_scene

    objects, sensors = robot_scene(skill.scene)
    sink = scene_view.SceneSink(objects, panda.name, sensors=sensors)
    for r in records:
        sink(r)
    assert sink._n == 30 and encoded == []

    from motorik.runtime.io.local import LocalIO

    io = LocalIO(panda.model, robot=panda.name)
    io.open_log(tmp_path / "world.mcap", {})
    sink.logger = io.log
    for r in records:
        sink(r)
    io.close()
    assert len(encoded) == 3  # every 10th of 30 records, into a real log
