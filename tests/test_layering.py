"""The architecture as a test: which package (and which room of the runtime) may import which.

Every ``import``/``from ... import`` in every module (also those inside functions: a lazy
import is still a dependency) is resolved to an absolute module name and checked against
the layering of README.md ("Layout"):

- packages: ``primitives``, ``robots``, ``learners`` know nothing of each other; ``tasks``
  imports only ``primitives``; the ``runtime`` wires everything. ``motorik.errors`` (the
  common error root) is open to all.
- the product never imports the lab (``lab/``: studies, application drivers, fixtures,
  uninstalled), nor ``bench`` or ``tests``: installed, they are not there.
- rooms of the runtime follow one tick's path, imports one way:
  ``cli -> service -> {loop, io, learning} -> control``; ``learning`` may use ``loop`` (it runs
  the tick) but ``io`` never imports ``loop``.
"""
from __future__ import annotations

import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("primitives", "robots", "learners", "tasks", "runtime", "errors")

# the checkout's folders beside the product: not installed, so the product may not import them
OUTSIDE = ("lab", "bench", "tests")

# package -> motorik packages it may import (besides itself and motorik.errors)
PACKAGE_ALLOWED = {
    "primitives": set(),
    "robots": set(),
    "learners": set(),
    "tasks": {"primitives"},
    "errors": set(),
    "runtime": {"primitives", "robots", "learners", "tasks"},
}

# room of the runtime -> rooms it may import (besides itself); "" is the runtime's face (__init__)
ROOM_ALLOWED = {
    "control": set(),
    "loop": {"control"},
    "io": {"control"},
    "learning": {"control", "loop"},
    "service": {"control", "loop", "io", "learning"},
    "cli": {"control", "loop", "io", "learning", "service", ""},
    "": {"control", "loop", "io", "learning", "service"},
}


def _modules():
    for pkg in PACKAGES:
        base = os.path.join(ROOT, pkg)
        for dirpath, _, files in os.walk(base):
            for f in files:
                if f.endswith(".py"):
                    path = os.path.join(dirpath, f)
                    rel = os.path.relpath(path, ROOT)[:-3].split(os.sep)
                    if rel[-1] == "__init__":
                        rel = rel[:-1]
                        is_pkg = True
                    else:
                        is_pkg = False
                    yield path, "motorik." + ".".join(rel), is_pkg


def _imports(path: str, module: str, is_pkg: bool) -> list[tuple[int, str]]:
    """Absolute names of the motorik modules imported by ``path`` (line, name)."""
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    package = module if is_pkg else module.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] in ("motorik", *OUTSIDE)]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                name = f"{base}.{node.module}" if node.module else base
            else:
                name = node.module or ""
            if name.split(".")[0] in OUTSIDE:
                out.append((node.lineno, name))
            elif name.startswith("motorik"):
                if node.module is None or name == "motorik":  # `from . import x` / `from motorik import x`
                    out += [(node.lineno, f"{name}.{a.name}") for a in node.names]
                else:
                    out.append((node.lineno, name))
    return out


def _package(name: str) -> str:
    if name.split(".")[0] in OUTSIDE:
        return name.split(".")[0]  # never allowed: not in PACKAGE_ALLOWED of any package
    parts = name.split(".")[1:]
    return parts[0] if parts else ""


def _room(name: str) -> str | None:
    parts = name.split(".")
    if len(parts) < 2 or parts[1] != "runtime":
        return None
    if len(parts) == 2:
        return ""
    return parts[2] if parts[2] in ROOM_ALLOWED else ""  # runtime/<module>.py at the root = the face


MODULES = list(_modules())


def test_every_package_is_found():
    found = {_package(m) for _, m, _ in MODULES}
    assert {"primitives", "robots", "learners", "tasks", "runtime", "errors"} <= found


@pytest.mark.parametrize("path,module,is_pkg", MODULES, ids=[m for _, m, _ in MODULES])
def test_imports_follow_the_layering(path, module, is_pkg):
    pkg = _package(module)
    room = _room(module)
    bad = []
    for line, name in _imports(path, module, is_pkg):
        target = _package(name)
        if target in ("", "errors") or target == pkg:
            pass
        elif target not in PACKAGE_ALLOWED[pkg]:
            bad.append(f"{os.path.relpath(path, ROOT)}:{line}: {pkg} imports {name}")
            continue
        if room is not None and _room(name) is not None:
            target_room = _room(name)
            if target_room != room and target_room not in ROOM_ALLOWED[room]:
                bad.append(f"{os.path.relpath(path, ROOT)}:{line}: runtime room {room or 'face'} imports {name}")
    assert not bad, "\n".join(bad)


def test_the_checker_sees_a_violation(tmp_path):
    """The resolver is not vacuous: a relative import from io into loop is named as one."""
    f = tmp_path / "x.py"
    f.write_text("from ..loop.tick import Runtime\nfrom motorik.robots import load_robot\n")
    imports = _imports(str(f), "motorik.runtime.io.x", False)
    assert (1, "motorik.runtime.loop.tick") in imports and (2, "motorik.robots") in imports
    assert _room("motorik.runtime.loop.tick") == "loop" and "loop" not in ROOM_ALLOWED["io"]
    g = tmp_path / "y.py"
    g.write_text("import numpy\nfrom lab.applications.tball import tball_reward\nimport bench.tick\n")
    imports = _imports(str(g), "motorik.runtime.learning.y", False)
    assert imports == [(2, "lab.applications.tball"), (3, "bench.tick")]
    assert all(_package(n) not in PACKAGE_ALLOWED["runtime"] for _, n in imports)
