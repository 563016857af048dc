"""`motorik learn` (issue 16, finding 7): what runs is what is recorded, the learned YAML is the
best evaluated parameters and says so, the curve starts at the start, and a resumed run
never silently continues another algorithm."""

import csv
import importlib.util
import json
from pathlib import Path

import pytest

from motorik.runtime.cli import main

_spec = importlib.util.spec_from_file_location("skill_learning", Path(__file__).with_name("test_skill_learning.py"))
_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_mod)
SKILL = _mod.SKILL  # three joint-space strokes of planar2 with two learnable switch phases

COMMON = ["--w-via", "10", "--w-acc", "1e-4", "--max-duration", "3", "--quiet"]


@pytest.fixture(scope="module")
def skill_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("cli") / "three.yaml"
    p.write_text(SKILL)
    return p


def _learn(skill_file, out, *args):
    return main(["learn", str(skill_file), "--out", str(out), *args, *COMMON])


def test_one_rollout_runs_one_or_is_refused(skill_file, tmp_path, capsys):
    assert _learn(skill_file, tmp_path / "e", "--algo", "enac", "--rollouts", "1") == 2
    err = capsys.readouterr().err
    assert "--rollouts: --algo enac needs at least 2 rollouts per update" in err and "got 1" in err
    assert not (tmp_path / "e" / "result.json").exists()
    assert _learn(skill_file, tmp_path / "p", "--algo", "power", "--rollouts", "1", "--iterations", "2") == 0
    rows = list(csv.DictReader(open(tmp_path / "p" / "learning_curve.csv")))
    assert [int(r["rollouts"]) for r in rows] == [0, 1, 2]  # the start, then one rollout per update
    assert json.loads((tmp_path / "p" / "result.json").read_text())["rollouts"] == 1


def test_learned_yaml_is_the_best_evaluated_point_not_the_final_mean(skill_file, tmp_path, capsys):
    """PI^BB, 2 updates x 2 rollouts, seed 2: the mean after update 1 returned -1.3272, the
    final mean -1.3354 (when written). The YAML, result.json and the output carry update 1's
    parameters and say so; the curve PNG and CSV start with the start (rollouts 0)."""
    out = tmp_path / "b"
    assert _learn(skill_file, out, "--algo", "pibb", "--iterations", "2", "--rollouts", "2", "--sigma", "0.4",
                  "--seed", "2") == 0
    printed = capsys.readouterr().out
    res = json.loads((out / "result.json").read_text())
    rows = list(csv.DictReader(open(out / "learning_curve.csv")))
    evals = [float(r["return_eval"]) for r in rows]
    assert rows[0]["rollouts"] == "0" and evals[0] == pytest.approx(res["initial_terms"]["return"])
    assert res["learned_terms"]["return"] == pytest.approx(max(evals))
    assert res["learned_source"] == f"mean after update {evals.index(max(evals))}"
    assert res["final_mean_return"] == pytest.approx(evals[-1])
    assert res["final_mean_return"] < res["learned_terms"]["return"]  # this case: the last step made it worse
    assert f"the best evaluated parameters: {res['learned_source']}" in printed
    header = (out / "three.learned.yaml").read_text().splitlines()[0]
    assert res["learned_source"] in header and "final mean returned" in header


def test_resuming_with_another_algorithm_is_refused(skill_file, tmp_path, capsys):
    """The issue's case: ``--algo pibb --out <an eNAC run>`` kept running eNAC while
    result.json said "pibb". Now it is refused, naming the saved and the passed algorithm,
    and nothing in the directory changes; other options of the same algorithm are refused
    too; the same options resume."""
    out = tmp_path / "r"
    assert _learn(skill_file, out, "--algo", "enac", "--rollouts", "2", "--iterations", "1") == 0
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    capsys.readouterr()
    assert _learn(skill_file, out, "--algo", "pibb", "--rollouts", "2", "--iterations", "2") == 2
    err = capsys.readouterr().err
    assert "session.pkl" in err and "started with a different algorithm" in err
    assert "EpisodicPolicyGradient (saved) vs PIBB (passed)" in err
    assert {f.name: f.read_bytes() for f in out.iterdir()} == before  # nothing was written
    assert _learn(skill_file, out, "--algo", "enac", "--rollouts", "2", "--iterations", "2", "--lr", "0.5") == 2
    assert "learning_rate" in capsys.readouterr().err
    # the same options resume, and what is recorded is what ran
    assert _learn(skill_file, out, "--algo", "enac", "--rollouts", "2", "--iterations", "2") == 0
    res = json.loads((out / "result.json").read_text())
    assert (res["algo"], res["iterations"]) == ("enac", 2)
    assert [int(r["rollouts"]) for r in csv.DictReader(open(out / "learning_curve.csv"))] == [0, 2, 4]
