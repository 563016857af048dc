"""Skill text from the wire is checked in a separate process, under hard limits.

A skill sent to ``cmd/load`` is untrusted. The loader bounds every stage it knows about
(`motorik.tasks.input_limits`: size, YAML aliases and nodes, expression inlining, forcing
weights, Petri state space), but the full check still parses, compiles and explores the
graph, which can take a second of CPU within those limits, and a stage nobody thought of
could take more. So the daemon never runs that check in the tick's process: a
`SkillChecker` hands the text to a long-lived worker process (``python -m
motorik.runtime.service.skill_check``) that

* runs at a lower CPU priority (``nice`` +`NICE` once started), so the tick's process wins a contended core;
* lives under an address-space limit (`MEMORY_BYTES`, ``RLIMIT_AS``): a load that would
  take gigabytes fails there with a ``MemoryError`` instead of swapping the robot's host;
* is killed when one check takes longer than `CHECK_SECONDS` of wall time, and restarted;
* is paced to `WORKER_SHARE` of one core: after a check that took w seconds of its CPU, the
  next check starts no earlier than w (1/`WORKER_SHARE` - 1) later, so a client that sends
  expensive skills back to back cannot keep a core busy (a cheap check costs milliseconds).

The worker answers with plain JSON (the problems it found, each located), never with code
or pickles, so a compromised worker cannot reach into the daemon. Only a text the worker
accepted is then built in the daemon (`loads_skill(..., analyse=False)`: the structural
analysis was the worker's), and that build is bounded by the same limits.

Wire format between the two: a 4-byte big-endian length, then one JSON object, each way.
"""
from __future__ import annotations

import os
import select
import signal
import struct
import subprocess
import sys
import threading
import time
import traceback
from typing import Iterable

import orjson

from motorik.tasks.errors import Loc, Problem, SkillError

from ..io.errors import WireError

__all__ = ["SkillChecker", "CHECK_SECONDS", "MEMORY_BYTES", "NICE"]

CHECK_SECONDS = 10.0  # wall time of one check before the worker is killed
STARTUP_SECONDS = 60.0  # a new worker imports the loader (~1 s of CPU) before its first check
MEMORY_BYTES = 1 << 30  # RLIMIT_AS of the worker (its idle size is ~0.3 GiB: numpy, the loader)
NICE = 5  # added to the worker's niceness once it has imported the loader (a third of a nice-0 share)
WORKER_SHARE = 0.5  # of one core, on average over back-to-back checks
_HEADER = struct.Struct(">I")


def _limit(name: str) -> str:
    value = {"CHECK_SECONDS": f"{CHECK_SECONDS:g} s", "MEMORY_BYTES": f"{MEMORY_BYTES >> 20} MiB"}[name]
    return f"limit runtime.service.skill_check.{name} = {value}"


class SkillChecker:
    """The daemon's side: one worker process, one check at a time (thread-safe).

    Parameters
    ----------
    roots : iterable of path
        The skill directories: every file a skill names must resolve inside them.
    seconds, memory_bytes : float, int
        The worker's limits (defaults `CHECK_SECONDS`, `MEMORY_BYTES`).
    robot : (name, joint count, frame names), optional
        The daemon's robot: the worker checks the frames and joints a skill for it names in
        the same pass as everything else (also when other stages failed), with the nearest
        name and the robot's frames (and a scene's objects) in each message.
    """

    def __init__(self, roots: Iterable[str | os.PathLike], *, seconds: float = CHECK_SECONDS,
                 memory_bytes: int = MEMORY_BYTES, robot: tuple[str, int, list[str]] | None = None):
        self.robot = None if robot is None else {"name": str(robot[0]), "nv": int(robot[1]),
                                                 "frames": [str(f) for f in robot[2]]}
        self.roots = [os.fspath(r) for r in roots]
        self.seconds = float(seconds)
        self.memory_bytes = int(memory_bytes)
        self._lock = threading.Lock()
        self._proc: subprocess.Popen | None = None
        self._ready = False  # the worker said it has imported the loader
        self._free_at = 0.0  # monotonic time before which the next check waits (WORKER_SHARE)
        self.restarts = 0  # workers killed or lost (limits hit)
        self._spawn()

    def _spawn(self) -> None:
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "motorik.runtime.service.skill_check", str(self.memory_bytes)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, close_fds=True)
        self._ready = False

    def wait_ready(self) -> None:
        """Block until the worker has imported the loader (a daemon waits for it before it
        serves, so that its first load is not seconds slower than the next). Raises WireError
        (code ``unavailable``) when it does not start within `STARTUP_SECONDS`."""
        with self._lock:
            if self._proc is not None:
                self._wait_ready()

    def _wait_ready(self) -> None:
        """Wait for the worker's 'ready' frame: its start-up is not charged to a check's time."""
        if self._ready:
            return
        reply = self._read_reply(self._proc, time.monotonic() + STARTUP_SECONDS)
        if reply != {"ready": True}:
            self._kill()
            self._spawn()
            raise WireError(f"cmd/load: the skill checker process did not start within {STARTUP_SECONDS:g} s",
                            code="unavailable")
        self._ready = True

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            proc.kill()
        if proc is not None:
            proc.wait()
            for f in (proc.stdin, proc.stdout):
                f.close()
        self.restarts += 1

    def check(self, text: str, *, name: str, base_dir: str) -> list[Problem]:
        """Check skill `text` in the worker; return its warnings.

        Raises
        ------
        SkillError
            The located problems of a skill that does not load (all of them in ``.problems``).
        WireError
            Code ``limit`` when the check ran out of time or memory (the worker is replaced).
        """
        request = orjson.dumps({"text": text, "name": name, "base_dir": base_dir, "roots": self.roots,
                                "robot": self.robot})
        with self._lock:
            if self._proc is None or self._proc.poll() is not None:
                if self._proc is not None:
                    self._kill()
                self._spawn()
            self._wait_ready()
            time.sleep(max(0.0, self._free_at - time.monotonic()))
            proc = self._proc
            deadline = time.monotonic() + self.seconds
            try:
                proc.stdin.write(_HEADER.pack(len(request)) + request)
                proc.stdin.flush()
                reply = self._read_reply(proc, deadline)
            except BrokenPipeError:
                reply = None
            if reply is None:  # timed out, or the worker died (the kernel's OOM killer, a signal)
                timed_out = time.monotonic() >= deadline
                self._kill()
                self._spawn()
                if timed_out:
                    raise WireError(f"cmd/load: checking the skill took longer than {self.seconds:g} s; refused "
                                    f"({_limit('CHECK_SECONDS')})", code="limit")
                raise WireError("cmd/load: the skill checker process died while checking this skill; refused "
                                f"(it runs under {_limit('MEMORY_BYTES')})", code="limit")
        self._free_at = time.monotonic() + reply.get("cpu", 0.0) * (1.0 / WORKER_SHARE - 1.0)
        if "memory" in reply:
            raise WireError(f"cmd/load: checking the skill needed more memory than allowed; refused "
                            f"({_limit('MEMORY_BYTES')})", code="limit")
        if "bug" in reply:  # a bug in the loader must surface as one, not as a user error
            raise RuntimeError(f"the skill checker failed: {reply['bug']}")
        problems = [Problem(sev, msg, Loc(*loc) if loc else None, code) for sev, msg, loc, code in reply["problems"]]
        errors = [p for p in problems if p.severity == "error"]
        if errors:
            raise SkillError(errors[0].message, errors[0].loc, problems=problems)
        return problems

    @staticmethod
    def _read_exactly(fd: int, n: int, deadline: float) -> bytes | None:
        chunks, got = [], 0
        while got < n:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                return None
            chunk = os.read(fd, min(n - got, 1 << 20))
            if not chunk:
                return None  # EOF: the worker is gone
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def _read_reply(self, proc: subprocess.Popen, deadline: float) -> dict | None:
        fd = proc.stdout.fileno()
        head = self._read_exactly(fd, _HEADER.size, deadline)
        if head is None:
            return None
        body = self._read_exactly(fd, _HEADER.unpack(head)[0], deadline)
        return None if body is None else orjson.loads(body)

    def close(self) -> None:
        with self._lock:
            proc, self._proc = self._proc, None
            if proc is not None:
                proc.stdin.close()  # the worker exits at end of input
                try:
                    proc.wait(timeout=2.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                proc.stdout.close()


# -- the worker process --------------------------------------------------------------------
def _text(s: str) -> str:
    return s.encode("utf-8", "backslashreplace").decode("utf-8")  # JSON-safe whatever a message quotes


def _problem(p: Problem) -> list:
    loc = [_text(p.loc.file), p.loc.line, p.loc.col] if p.loc is not None else None
    return [p.severity, _text(p.message), loc, p.code]


def _check_one(req: dict) -> dict:
    from motorik.tasks.loader import loads_with_problems

    try:
        _, P = loads_with_problems(req["text"], req["name"], req["base_dir"], roots=req["roots"])
        robot, declared = req.get("robot"), P.declared
        if robot is not None and declared is not None and declared.robot == robot["name"]:
            from motorik.tasks.skill import robot_name_problems

            P.items.extend(robot_name_problems(declared.env, declared.scene, robot["name"], robot["nv"], robot["frames"]))
    except MemoryError:
        return {"memory": True}
    except RecursionError:  # the loader bounds depth itself; this is the last resort, located at the top
        P_items = [Problem("error", "skill nested too deeply to check", Loc(req["name"], 1, 1))]
        return {"problems": [_problem(p) for p in P_items]}
    return {"problems": [_problem(p) for p in P.items]}


def _serve(memory_bytes: int) -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the daemon's Ctrl-C is the daemon's; it closes our stdin
    import motorik.primitives  # noqa: F401 - before the first request, not inside it (at the daemon's start,
    import motorik.tasks.loader  # noqa: F401 - so at normal priority: it is a second of CPU)
    os.nice(NICE)

    fin, fout = sys.stdin.buffer, sys.stdout.buffer
    ready = orjson.dumps({"ready": True})
    fout.write(_HEADER.pack(len(ready)) + ready)
    fout.flush()
    while True:
        head = fin.read(_HEADER.size)
        if len(head) < _HEADER.size:
            return  # the daemon closed our input
        req = orjson.loads(fin.read(_HEADER.unpack(head)[0]))
        cpu = time.process_time()
        try:
            reply = _check_one(req)
        except MemoryError:
            reply = {"memory": True}
        except Exception:  # noqa: BLE001 - a loader bug: reported to the daemon, which raises it as a bug
            reply = {"bug": traceback.format_exc(limit=8)}
        reply["cpu"] = time.process_time() - cpu
        out = orjson.dumps(reply)
        fout.write(_HEADER.pack(len(out)) + out)
        fout.flush()


if __name__ == "__main__":
    _serve(int(sys.argv[1]))
