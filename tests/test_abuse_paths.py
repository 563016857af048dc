"""Every path a skill names stays inside the skill directories, with one answer for all failures (issue 17)."""
import json
import os
import re

import pytest

from abuse_cases import naming_file, naming_library
from motorik.primitives import DiscreteDMP, PrimitiveLibrary, save_primitive
from motorik.tasks import loads_skill
from motorik.tasks.errors import SkillError

SECRET = "s3cr3t-value-never-echoed"


@pytest.fixture
def tree(tmp_path):
    """skills/ (the root) with a good primitive, a library, links out; outside/ with files to protect."""
    root, outside = tmp_path / "skills", tmp_path / "outside"
    (root / "sub").mkdir(parents=True)
    outside.mkdir()
    save_primitive(root / "good.json", DiscreteDMP(1, 5, g=[0.1]))
    lib = PrimitiveLibrary(root / "lib")
    lib.add("stroke", DiscreteDMP(1, 5, g=[0.2]))
    save_primitive(outside / "real.json", DiscreteDMP(1, 5))
    (outside / "bad.json").write_text(json.dumps({"format": SECRET}))
    (outside / "notjson.json").write_text(f"{SECRET}\n")
    (root / "leak.json").symlink_to(outside / "real.json")
    (root / "lib" / "escape.json").symlink_to(outside / "real.json")
    (root / "outlib").symlink_to(outside)
    (root / "inside_bad.json").write_text(json.dumps({"format": SECRET}))
    return root, outside


def load(text, root, base=None):
    return loads_skill(text, name="<cmd/load>", base_dir=str(base or root), roots=[root])


def refusal(text, root):
    with pytest.raises(SkillError) as info:
        load(text, root)
    exc = info.value
    assert exc.code == "forbidden", str(exc)
    return str(exc)


def test_files_inside_the_roots_load(tree):
    root, _ = tree
    assert load(naming_file("good.json"), root).primitives["p"].dmp.g.tolist() == [0.1]
    assert load(naming_file("sub/../good.json"), root).primitives["p"].dmp.g.tolist() == [0.1]
    assert load(naming_file(str(root / "good.json")), root)  # absolute, but inside
    assert load(naming_library("lib"), root).primitives["p"].dmp.g.tolist() == [0.2]


def test_every_way_out_gets_the_same_forbidden_answer(tree):
    root, outside = tree
    attempts = {
        "absolute outside, exists": naming_file(str(outside / "real.json")),
        "absolute outside, missing": naming_file(str(outside / "nothing.json")),
        "outside, invalid JSON": naming_file(str(outside / "notjson.json")),
        "outside, a field value": naming_file(str(outside / "bad.json")),
        "dot-dot": naming_file("../outside/real.json"),
        "dot-dot missing": naming_file("../outside/nothing.json"),
        "deep dot-dot": naming_file("../../../../../../etc/hostname"),
        "/etc/shadow": naming_file("/etc/shadow"),
        "/proc/self/environ": naming_file("/proc/self/environ"),
        "symlink out of the root": naming_file("leak.json"),
        "missing inside": naming_file("nothing.json"),
        "a directory, not a file": naming_file("sub"),
        "home": naming_file("~/x.json"),
        "library /etc": naming_library("/etc", "passwd"),
        "library through a symlinked dir": naming_library("outlib", "real"),
        "library entry symlinked out": naming_library("lib", "escape"),
        "library missing": naming_library("nolib"),
    }
    answers = {}
    for what, text in attempts.items():
        msg = refusal(text, root)
        assert SECRET not in msg
        # the same words whatever happened: only the path as written differs
        answers[what] = re.sub(r"'[^']*' is forbidden", "'<path>' is forbidden", msg.split(": ", 1)[1])
    file_answers = {a for w, a in answers.items() if not w.startswith("library")}
    assert len(file_answers) == 1, file_answers
    assert "no such" not in next(iter(file_answers)).lower() and "json" not in next(iter(file_answers)).lower()


def test_a_broken_file_inside_the_roots_is_not_echoed(tree):
    root, _ = tree
    with pytest.raises(SkillError) as info:
        load(naming_file("inside_bad.json"), root)
    assert SECRET not in str(info.value) and "not a valid motorik primitive file" in str(info.value)


def test_unconfined_loads_keep_their_details(tree, tmp_path):
    root, outside = tree
    # a user's own skill on their own machine (no roots): any readable file, real messages
    skill = loads_skill(naming_file(str(outside / "real.json")), base_dir=str(root))
    assert skill.primitives["p"].dmp.n_basis == 5
    with pytest.raises(SkillError, match=r"primitive file 'nothing.json' not found \(looked in"):
        loads_skill(naming_file("nothing.json"), base_dir=str(root))
    with pytest.raises(SkillError, match=SECRET):  # local use: the user sees their own file's problem
        loads_skill(naming_file(str(outside / "bad.json")), base_dir=str(root))


def test_root_behind_a_symlink_still_confines(tree, tmp_path):
    root, outside = tree
    alias = tmp_path / "alias"
    alias.symlink_to(root)
    assert load(naming_file("good.json"), alias, base=alias)
    with pytest.raises(SkillError, match="is forbidden"):
        load(naming_file("../outside/real.json"), alias, base=alias)
