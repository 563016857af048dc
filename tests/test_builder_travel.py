"""Python skills that travel (issue 23, item 5): a SkillBuilder skill with a fitted DMP is its
YAML, exactly; a ``.py`` skill file runs, checks and re-simulates; the daemon takes its YAML;
the builder has a call for every key of the format."""
import dataclasses
import inspect
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from motorik.primitives import DiscreteDMP, RhythmicDMP
from motorik.primitives.serialization import primitive_to_dict
from motorik.runtime.io import call
from motorik.runtime.io.log.metadata import read_metadata
from motorik.tasks import SkillBuilder, load_skill, loads_skill
from motorik.tasks.errors import SkillError
from motorik.tasks.loader import load_with_problems
from motorik.tasks.schema import SECTIONS

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def _fitted() -> DiscreteDMP:
    """A DMP fitted to a curved 3-D hand path (weights far from zero, floats with long expansions)."""
    t = np.linspace(0.0, 1.5, 301)
    y = np.stack([0.45 + 0.1 * t, 0.12 * np.sin(2.1 * t), 0.5 - 0.08 * t ** 2], axis=1)
    return DiscreteDMP.fit(t, y, n_basis=15)


def _builder() -> SkillBuilder:
    b = SkillBuilder("py_reach", robot="panda")
    b.primitive("reach", frame="panda_hand", dmp=_fitted(), done_when={"phase": 0.99})
    b.primitive("wave", joints=[6], dmp=RhythmicDMP(1, 8, period=0.8, theta=np.linspace(-3, 3, 8), n_cycles=2))
    b.mode("reach", active=["reach"]).edge("reach", "wave", when="done('reach')")
    b.mode("wave", active=["wave"], final=True)
    return b


def test_a_fitted_dmp_is_written_as_its_saved_form_and_loads_back_exactly():
    b = _builder()
    skill = b.build()
    assert "<DiscreteDMP" not in skill.source and "format: motorik-primitive" in skill.source
    again = loads_skill(skill.source)
    for name in ("reach", "wave"):
        built, loaded = skill.primitives[name].dmp, again.primitives[name].dmp
        assert primitive_to_dict(loaded) == primitive_to_dict(built)  # every float, bit for bit
    assert np.abs(skill.primitives["reach"].dmp.theta).max() > 1.0  # the weights were not zero to begin with


def test_a_saved_dmp_in_yaml_is_checked_like_a_file():
    rec = primitive_to_dict(_fitted())
    rec["tau"] = 1e300  # finite but absurd: the DMP's own bound refuses it, located at the primitive
    b = SkillBuilder("bad", robot="panda")
    b.primitive("reach", frame="panda_hand", dmp=rec)
    b.mode("reach", active=["reach"], final=True)
    with pytest.raises(SkillError, match=r"primitive 'reach': dmp: .*tau"):
        b.build()
    rec = primitive_to_dict(_fitted())
    rec["n_basis"], rec["theta"] = 6000, [0.0]  # over the per-primitive basis limit, before any allocation
    text = f"skill: s\nrobot: panda\nprimitives:\n  p: {{frame: panda_hand, dmp: {json.dumps(rec)}}}\n" \
           "automaton: {modes: {m: {active: [p], final: true}}}\n"
    with pytest.raises(SkillError, match=r"<string>:4:\d+: primitive 'p': dmp: n_basis 6000 is more than 5000"):
        loads_skill(text)


def test_the_builder_has_a_call_for_every_key_of_the_format():
    params = lambda f: set(inspect.signature(f).parameters) - {"self"}
    # keys spelled otherwise in Python (keywords, or a positional argument)
    spelled = {"skill": {"skill": "name"}, "primitive": {"name": "lib_name"}, "edge": {"to": "target"},
               "transition": {"in": "inputs", "out": "outputs"}}
    covered = {
        "skill": params(SkillBuilder.__init__) | {"constants", "learnable", "primitives", "scene", "limits",
                                                  "learning", "automaton", "petri"},
        "primitive": params(SkillBuilder.primitive),
        "mode": params(SkillBuilder.mode) | {"exits"},  # exits: SkillBuilder.edge
        "edge": params(SkillBuilder.edge),
        "automaton": {"start", "modes"},  # SkillBuilder.start, .mode
        "place": params(SkillBuilder.place),
        "transition": params(SkillBuilder.transition),
        "petri": {"places", "transitions", "marking", "final"},  # .place, .transition, .marking, .final
        "limits": params(SkillBuilder.limits),
        "learning": params(SkillBuilder.learning),
    }
    for name in ("constant", "learnable", "scene", "limits", "learning", "mode", "edge", "start", "place",
                 "transition", "marking", "final"):
        assert callable(getattr(SkillBuilder, name))
    for section, have in covered.items():
        keys = {spelled.get(section, {}).get(k, k) for k in SECTIONS[section]}
        missing = keys - have
        assert not missing, f"SkillBuilder has no keyword for {section} keys {sorted(missing)}"


def _law(spec):
    """A force law's (or a learning section's) values, without where they were written."""
    return dataclasses.replace(spec, loc=None, **({"locs": {}} if hasattr(spec, "locs") else {}))


def test_scene_force_limits_and_learning_from_the_builder_equal_the_yaml():
    """tumble_box (a scene, a pushing force law on a learnable, learning in its world) rebuilt with
    the builder from its own file's sections is the same skill."""
    import yaml
    path = os.path.join(ROOT, "skills", "tumble_box.yaml")
    with open(path) as fh:
        doc = yaml.safe_load(fh)
    from_yaml = load_skill(path)
    b = SkillBuilder(doc["skill"], robot=doc["robot"], base_dir=os.path.dirname(path))
    b.scene(doc["scene"])
    b.limits(velocity=1.5)
    b.learning(**doc["learning"])
    for k, v in (doc.get("constants") or {}).items():
        b.constant(k, v)
    for k, v in (doc.get("learnable") or {}).items():
        b.learnable(k, **v) if isinstance(v, dict) else b.learnable(k, v)
    for name, p in doc["primitives"].items():
        kw = {("lib_name" if k == "name" else k): v for k, v in p.items()}
        b.primitive(name, **kw)
    modes = doc["automaton"]["modes"]
    for name, m in modes.items():
        b.mode(name, **{k: v for k, v in m.items() if k != "exits"})
    for name, m in modes.items():
        for e in m.get("exits") or []:
            b.edge(name, e.pop("to"), **e)
    skill = b.build()
    assert set(skill.primitives) == set(from_yaml.primitives)
    pressing = [n for n, p in from_yaml.primitives.items() if p.force is not None]
    assert pressing and all(_law(skill.primitives[n].force) == _law(from_yaml.primitives[n].force) for n in pressing)
    assert [o.name for o in skill.scene.objects] == [o.name for o in from_yaml.scene.objects]
    assert from_yaml.limits is None and skill.limits is not None  # the builder's tighter velocity limit
    assert skill.learning is not None and _law(skill.learning) == _law(from_yaml.learning)
    # and its source is a YAML skill of its own, with the same world and laws
    again = loads_skill(skill.source, base_dir=os.path.dirname(path))
    assert [o.name for o in again.scene.objects] == [o.name for o in skill.scene.objects]
    assert all(_law(again.primitives[n].force) == _law(skill.primitives[n].force) for n in pressing)


PY_SKILL = textwrap.dedent('''\
    import numpy as np
    from motorik.primitives import DiscreteDMP
    from motorik.tasks import SkillBuilder

    t = np.linspace(0.0, 1.0, 201)
    y = np.stack([0.45 + 0.1 * t, 0.1 * np.sin(np.pi * t), 0.5 - 0.05 * t], axis=1)
    b = SkillBuilder("py_reach", robot="panda")
    b.primitive("reach", frame="panda_hand", dmp=DiscreteDMP.fit(t, y, n_basis=12), done_when={"phase": 0.99})
    b.mode("reach", active=["reach"], final=True)
    skill = b
''')


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "motorik.runtime.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=240)


def test_a_python_skill_file_checks_runs_logs_its_yaml_and_resimulates(tmp_path):
    (tmp_path / "py_reach.py").write_text(PY_SKILL)
    out = _cli("check", "py_reach.py", cwd=tmp_path)
    assert out.returncode == 0 and "py_reach.py: ok" in out.stdout, out.stdout + out.stderr
    out = _cli("run", "py_reach.py", "--fast", "--log", "run.mcap", "--no-plot", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    source = read_metadata(tmp_path / "run.mcap")["skill_source"]
    assert "format: motorik-primitive" in source and loads_skill(source).name == "py_reach"
    out = _cli("replay", "--resim", "run.mcap", cwd=tmp_path)
    assert out.returncode == 0 and "-> identical" in out.stdout, out.stdout + out.stderr


@pytest.mark.parametrize("body, where, what", [
    ("x = 1\nskill = undefined_name\n", 2, "raised NameError: name 'undefined_name' is not defined"),
    ("from motorik.tasks import SkillBuilder\nb = SkillBuilder('s', robot='panda')\n"
     "b.primitive('p', frame='panda_hand', discrete={'duration': 1.0})\nb.edge('nowhere', 'p')\n"
     "b.mode('p', active=['p'], final=True)\nskill = b\n", 4, "edge from unknown mode 'nowhere'"),
    ("answer = 42\n", 1, "defines `skill` at module level: a SkillBuilder or a built Skill"),
    ("def f(:\n", 1, "invalid Python"),
])
def test_a_broken_python_skill_is_located_in_its_file(tmp_path, body, where, what):
    path = tmp_path / "broken.py"
    path.write_text(body)
    skill, P = load_with_problems(path)
    assert skill is None and P.errors
    first = P.errors[0]
    assert first.loc.file == str(path) and first.loc.line == where and what in first.message, (first.loc, first.message)
    out = _cli("check", "broken.py", cwd=tmp_path)
    assert out.returncode != 0 and f"broken.py:{where}:" in out.stdout + out.stderr
    assert "Traceback" not in out.stdout + out.stderr


def test_a_confined_load_never_runs_a_python_file(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.py"
    path.write_text(f"open({str(marker)!r}, 'w').write('x')\n")
    skill, P = load_with_problems(path, roots=[tmp_path])
    assert skill is None and "runs code and is not loaded here" in P.errors[0].message
    assert not marker.exists()


def test_the_daemon_takes_a_built_skill_as_its_yaml(tmp_path):
    from test_daemon import start_daemon, stop
    proc, session = start_daemon(tmp_path)
    try:
        source = _builder().build().source
        result = call(session, "panda", "load", {"yaml": source, "start": True}, timeout=60.0)
        assert result["skill"] == "py_reach", result
        status = call(session, "panda", "status")
        assert status["state"] in ("running", "done"), status
    finally:
        session.close()
        stop(proc)
