"""The command line as a user sees it: `motorik run` from a pipe has no progress bar running
into the summary, ``--keep-open`` keeps the live view up after the skill ends until Ctrl-C, and
`motorik daemon` prints one line per command."""
import os
import signal
import socket
import subprocess
import sys
import time

from motorik.runtime.io import CommandError, call, endpoint, free_port, open_session
from test_daemon import wait_answering

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REACH = os.path.join(ROOT, "skills", "reach.yaml")
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def test_output_to_a_pipe_has_no_progress_bar_in_the_summary():
    proc = subprocess.run([sys.executable, "-m", "motorik.runtime.cli", "run", REACH, "--fast", "--no-bus", "--no-log"],
                          capture_output=True, text=True, timeout=120, env=ENV)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("skill 'reach' on panda: ") and "final state: hold (done)" in lines[1], lines
    assert "tick/s" not in proc.stdout + proc.stderr and "\r" not in proc.stdout + proc.stderr


def test_keep_open_holds_the_live_view_after_the_skill_until_ctrl_c():
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "run", REACH, "--fast", "--no-log", "--no-bus",
                             "--foxglove", "--foxglove-port", str(port), "--keep-open"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    try:
        lines = []
        while not any("holding in real time" in ln for ln in lines):
            line = proc.stdout.readline()
            assert line, (lines, proc.stderr.read())
            lines.append(line)
        assert f"ws://127.0.0.1:{port}" in lines[-1] and lines[-1].startswith("skill done at t=")
        time.sleep(1.0)
        assert proc.poll() is None  # still up after the skill ended
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            pass  # the live view still accepts a viewer
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    summary = [ln for ln in out.splitlines() if ln.startswith("skill 'reach'")]
    assert summary, out
    t_end = float(summary[0].split(", ")[1].split(" s simulated")[0])
    t_done = float(lines[-1].split("t=")[1].split(" s")[0])
    # it went on ticking (holding) while left open; real time on a loaded machine may lag, so no rate is asserted
    assert t_end > t_done + 0.05


def test_the_daemon_prints_one_line_per_command():
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--listen", endpoint(port), "--fast",
                             "--no-log", "--skills", os.path.join(ROOT, "skills")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)
    try:
        assert proc.stdout.readline().strip() == f"listening on {endpoint(port)}"
        with open_session(connect=endpoint(port)) as s:
            wait_answering(s, "panda", proc, seconds=20)
            n_status = 1
            try:
                call(s, "panda", "load", {"path": "nope.yaml"})
            except CommandError:
                pass
            call(s, "panda", "load", {"yaml": open(REACH).read(), "start": False})
        lines = []
        while len(lines) < n_status + 2:
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
            if " -> " in line:
                lines.append(line.rstrip("\n"))
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    assert all(len(ln.split(" ", 2)[0]) == 12 for ln in lines)  # HH:MM:SS.mmm
    assert lines[-3].split(" ", 1)[1].startswith("status {} -> ok (")
    assert lines[-2].split(" ", 1)[1].startswith('load {"path": "nope.yaml"} -> error ')
    assert "nope.yaml" in lines[-2]
    load = lines[-1].split(" ", 1)[1]
    assert load.startswith('load {"yaml": "# A sequential reach: move the... (') and "chars)" in load and load.endswith("ms)")
    assert "-> ok (" in load and len(load) < 200  # the YAML text is not printed whole


def test_the_readme_python_logging_examples_write_replayable_logs(tmp_path, monkeypatch):
    """The two README snippets, executed as written (in a scratch directory), give complete logs."""
    import re

    from motorik.runtime.io.log.mcap_log import is_complete, read_messages
    from motorik.runtime.io.log.metadata import read_metadata

    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "McapLogger" in b or "run_skill_file" in b]
    assert len(blocks) == 2
    monkeypatch.chdir(tmp_path)
    os.symlink(os.path.join(ROOT, "skills"), tmp_path / "skills")
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
    for name in ("reach.mcap", "reach-by-hand.mcap"):
        path = tmp_path / "runs" / name
        assert is_complete(path)
        topics = {m.topic for m in read_messages(path)}
        assert {"motorik/panda/state", "motorik/panda/events", "motorik/panda/tf"} <= topics
        assert "skill_source" in read_metadata(path)
