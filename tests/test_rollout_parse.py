"""runtime/learning/rollout.py: an episode's skill comes from the source's YAML tree parsed once
per process; it is the skill loads_skill makes, and building it leaves the tree unchanged."""
import os

import numpy as np

from motorik.runtime.learning import rollout as rollout_mod
from motorik.runtime.learning.world_episodes import WorldRollout
from motorik.tasks import loads_skill

TBALL = os.path.join(os.path.dirname(__file__), "..", "skills", "tball.yaml")


def test_episodes_build_from_one_parse_and_match_a_fresh_load(monkeypatch):
    ro = WorldRollout(TBALL)
    th = ro.clip(ro.theta0 + 0.05 * (ro.high - ro.low) * np.random.default_rng(3).standard_normal(ro.n_params))
    root = rollout_mod._parsed(ro.source, ro.file)
    before = root.plain()
    a, b = ro.skill(th), ro.skill(th)
    assert rollout_mod._parsed(ro.source, ro.file) is root  # parsed once
    assert root.plain() == before  # building twice changed nothing in the shared tree
    fresh = loads_skill(ro.source, name=ro.file, base_dir=ro.base_dir)
    fresh.set_parameters(dict(zip(ro.param_names, th[:len(ro.param_names)].tolist())))
    for s in (a, b):
        assert s.parameters == fresh.parameters and s.frames_used == fresh.frames_used
        assert list(s.primitives) == list(fresh.primitives)
    # the episode's return is that of skills parsed anew for every episode
    cached = ro.run(th).ret
    monkeypatch.setattr(rollout_mod, "_parsed", lambda source, file: rollout_mod._PARSED.clear()
                        or __import__("motorik.tasks.yamlsrc", fromlist=["parse_yaml"]).parse_yaml(source, file))
    assert ro.run(th).ret == cached
