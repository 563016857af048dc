"""A primitive's (re)start on the compiled path reads the compiled model's terms of the tick
(`compiled.StartModel`), not a second Python ``computeAllTerms``: the same numbers to round-off
(the Python and the compiled Pinocchio are separate builds), and no Python model compute at
all while a skill switches modes. Real Pinocchio, DART and the compiled core."""
import os

import numpy as np
import pytest

from motorik.robots import load_robot
from motorik.robots.model import RobotModel
from motorik.runtime.control import compiled as compiled_core
from motorik.runtime.learning.world_runtime import make_runtime
from motorik.runtime.loop.config import RuntimeConfig
from motorik.tasks import load_skill

pytestmark = pytest.mark.skipif(not compiled_core.available(), reason="compiled core not built")
SKILLS = os.path.join(os.path.dirname(__file__), "..", "skills")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_the_start_model_reads_the_compiled_terms_of_the_tick(panda):
    """The view serves the compiled model's own terms (which equal RobotModel's:
    tests/test_core_tick.py::test_model_terms_equal_robot_model), as copies of this tick's."""
    model = panda.model
    cmodel = compiled_core.CompiledModel(model, ["panda_hand", "panda_link4"])
    view = compiled_core.StartModel(cmodel)
    q = model.q_rest + np.linspace(-0.5, 0.5, model.nv)
    cmodel.compute(q, np.linspace(1.0, -1.0, model.nv))
    model.compute(q, np.linspace(1.0, -1.0, model.nv))
    for f, slot in cmodel.slots.items():
        assert np.array_equal(view.position(f), cmodel.positions[f])
        assert np.array_equal(view.rotation(f), cmodel.core.rotation(slot))
        assert np.array_equal(view.jacobian(f), cmodel.core.jacobian(slot))
        np.testing.assert_allclose(view.position(f), model.position(f), rtol=0, atol=1e-14)  # [m], ~1 m
    assert view.M is cmodel.M
    p = view.position("panda_hand")
    kept = p.copy()
    cmodel.compute(model.q_rest, np.zeros(model.nv))  # the next tick's compute
    assert np.array_equal(p, kept) and not np.array_equal(p, view.position("panda_hand"))  # a copy, not the view


def test_mode_switches_on_the_compiled_path_compute_no_python_model(panda, monkeypatch):
    """tumble_box switches approach -> push (a force primitive) -> withdraw: every start reads
    the compiled model; RobotModel.compute is not called once after the runtime is built."""
    rt = make_runtime(load_skill(os.path.join(SKILLS, "tumble_box.yaml")), panda, config=RuntimeConfig(realtime=False))
    assert rt._active.compiled is not None
    calls = []
    real = RobotModel.compute
    monkeypatch.setattr(RobotModel, "compute", lambda self, q, qd: calls.append(1) or real(self, q, qd))
    labels = set()
    for _ in range(3200):
        r = rt.tick()
        labels.add(r.label)
    assert {"approach", "push", "withdraw"} <= labels, labels
    assert calls == []
