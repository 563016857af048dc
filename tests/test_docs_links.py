"""Every Markdown file the code and the docs point to exists in the repository (a docstring
once pointed to a design document that was never part of it)."""
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SKIP = {".git", ".venv", ".venv-zenoh", "runs", "node_modules", "__pycache__", ".pytest_cache", "build"}
MD = re.compile(r"(?<![\w/.-])((?:[\w.-]+/)*[\w.-]+\.md)\b")


def _files():
    for d, dirs, files in os.walk(ROOT):
        dirs[:] = [x for x in dirs if x not in SKIP and not x.endswith(".egg-info")]
        for f in files:
            if f.endswith((".py", ".md", ".yaml", ".toml")) or f == "Makefile":
                yield os.path.join(d, f)


def test_referenced_markdown_files_exist():
    present = {os.path.relpath(p, ROOT) for p in _files() if p.endswith(".md")}
    names = {os.path.basename(p) for p in present}
    missing = []
    for path in _files():
        text = open(path, encoding="utf-8", errors="replace").read()
        for ref in set(MD.findall(text)):
            here = os.path.relpath(os.path.normpath(os.path.join(os.path.dirname(path), ref)), ROOT)
            if ref in present or here in present or (("/" not in ref) and ref in names):
                continue
            missing.append(f"{os.path.relpath(path, ROOT)}: {ref}")
    assert not missing, missing
