"""A daemon started where there is no ./skills serves the shipped skills (as `motorik run reach`
runs one from anywhere): from a fresh install's directory, ``load {"path": "reach.yaml"}`` was
refused as outside the skill directories."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from motorik.runtime.cli.daemon import default_skill_dirs
from motorik.runtime.cli.shipped import shipped_dir
from motorik.runtime.io import CommandError, call, endpoint, free_port, open_session
from test_daemon import LOAD_TIMEOUT, stop, wait_answering


def test_the_default_is_the_local_skills_folder_else_the_shipped_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert default_skill_dirs() == [str(shipped_dir())]
    (tmp_path / "skills").mkdir()
    assert default_skill_dirs() == ["skills"]  # a user's own folder wins, as before


def test_a_daemon_outside_a_checkout_loads_a_shipped_skill_by_its_file_name(tmp_path):
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--listen", endpoint(port), "--fast",
                             "--log-dir", str(tmp_path / "logs")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=tmp_path)
    session = None
    try:
        assert proc.stdout.readline().strip() == f"listening on {endpoint(port)}", proc.stderr.read()
        session = open_session(connect=endpoint(port))
        wait_answering(session, "panda", proc)
        assert call(session, "panda", "load", {"path": "reach.yaml"}, timeout=LOAD_TIMEOUT)["skill"] == "reach"
        with pytest.raises(CommandError, match="forbidden"):  # still confined to that folder
            call(session, "panda", "load", {"path": "../reach.yaml"}, timeout=LOAD_TIMEOUT)
    finally:
        if session is not None:
            session.close()
        stop(proc)
