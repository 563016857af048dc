"""What ships: the wheel and the sdist hold the whole product and nothing of the lab.

The package list is discovered by setup.py from its PACKAGE_DIRS (no hand-kept list that a new
sub-package can fall out of: a wheel built from such a list held 139 of 204 modules and
`motorik --help` died on `motorik.runtime.control.errors`). The wheel is the one `make` built
for the install check (MOTORIK_WHEEL_DIR); run alone, the test builds it (the compiled core
makes that take minutes).
"""
from __future__ import annotations

import ast
import os
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# import name -> folder, as setup.py maps them (read from setup.py itself, not repeated here)
_setup = ast.parse((ROOT / "setup.py").read_text())
PACKAGE_DIRS = next(ast.literal_eval(n.value) for n in _setup.body
                    if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "PACKAGE_DIRS")
LAB_FOLDERS = ("lab", "bench", "tests")


def tree_files() -> dict[str, str]:
    """Files of the product in the checkout: their path inside the installed package -> source path.

    Python modules of every folder under PACKAGE_DIRS (all of them: a folder of modules
    without an ``__init__.py`` would be a package the discovery misses, and this lists it
    so that the comparison fails), the shipped skills, the robot URDFs and the configs.
    """
    out = {}
    for name, folder in PACKAGE_DIRS.items():
        base = ROOT / folder
        for path in base.rglob("*"):
            if "__pycache__" in path.parts or not path.is_file():
                continue
            rel = path.relative_to(base)
            if path.suffix == ".py" or (folder == "skills" and path.suffix == ".yaml") or path.suffix in (".urdf", ".json5"):
                out["/".join([*name.split("."), *rel.parts])] = str(path)
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    d = os.environ.get("MOTORIK_WHEEL_DIR")
    found = sorted((ROOT / d).glob("motorik-*.whl")) if d else []
    if found:
        return found[-1]
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation", "-w", str(out),
                    str(ROOT)], check=True, cwd=ROOT)
    return next(out.glob("motorik-*.whl"))


def test_the_wheel_holds_every_module_of_the_tree_and_nothing_else(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {n for n in names if not n.startswith("motorik-") and n.endswith((".py", ".yaml", ".urdf", ".json5"))}
    expected = set(tree_files())
    assert not expected - shipped, f"in the tree, not in the wheel: {sorted(expected - shipped)[:20]}"
    assert not shipped - expected, f"in the wheel, not in the tree: {sorted(shipped - expected)[:20]}"
    # the compiled core, and the docs the CLI and the errors point users to
    assert any(n.startswith("motorik/runtime/control/_core.") and n.endswith(".so") for n in names)
    for folder, doc in (("tasks", "FORMAT"), ("learners", "GUIDE"), ("primitives", "FORMULATION")):
        assert f"motorik/{folder}/{doc}.md" in names
    assert not any(n.startswith(LAB_FOLDERS) or "/studies/" in n for n in names)
    assert not any(n.startswith("motorik/runtime/control/core/") for n in names)  # C++ sources: sdist only


def test_the_sdist_builds_the_product_and_leaves_the_lab_out(tmp_path):
    subprocess.run([sys.executable, "-m", "build", "--sdist", "--no-isolation", "--outdir", str(tmp_path), str(ROOT)],
                   check=True, cwd=ROOT, capture_output=True)
    sdist = next(tmp_path.glob("motorik-*.tar.gz"))
    with tarfile.open(sdist) as tar:
        members = {m.name.split("/", 1)[1] for m in tar.getmembers() if "/" in m.name}
    sources = {str(Path(p).relative_to(ROOT)) for p in tree_files().values()}
    assert not sources - members, f"in the tree, not in the sdist: {sorted(sources - members)[:20]}"
    core = {str(p.relative_to(ROOT)) for p in (ROOT / "runtime/control/core").iterdir() if p.suffix in (".cpp", ".hpp")}
    assert core and not core - members  # the sdist builds the compiled core
    assert {"setup.py", "pyproject.toml", "README.md"} <= members
    assert not any(m.startswith(tuple(f + "/" for f in LAB_FOLDERS)) for m in members)


def test_every_folder_of_modules_is_a_package():
    """A folder of .py files without __init__.py would be skipped by discovery (and ship broken)."""
    missing = []
    for folder in PACKAGE_DIRS.values():
        for path in (ROOT / folder).rglob("*.py"):
            if "__pycache__" not in path.parts and not (path.parent / "__init__.py").is_file():
                missing.append(str(path.parent.relative_to(ROOT)))
    assert not missing, f"folders of modules without an __init__.py: {sorted(set(missing))}"


def test_the_shipped_skills_resolve_by_name():
    from motorik.runtime.cli.shipped import shipped_names, skill_path

    names = shipped_names()
    assert names == sorted(p.stem for p in (ROOT / "skills").glob("*.yaml"))
    assert Path(skill_path("reach")).read_bytes() == (ROOT / "skills" / "reach.yaml").read_bytes()
    assert skill_path("reach.yaml") == skill_path("reach")
    assert skill_path("no_such_skill") == "no_such_skill"  # passed on: the loader says "cannot read"
    assert skill_path("../skills/reach") == "../skills/reach"  # names only, never a path into the package
