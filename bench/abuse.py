"""The loop's rate while the daemon is under attack (issues 17 and 24), against its own idle rate.

    .venv/bin/python bench/abuse.py [--idle 8] [--loads 100] [--clients 4] [--clients-seconds 10] [--petri 20]
                                    [--phases hostile,clients,petri,body,stopped,idleconn,logs] [--attack-seconds 10]
    .venv/bin/python bench/abuse.py --property 10000      # generated command sequences (issue 24)

A real-time daemon (1 kHz, logging on) in its own process; a state subscriber in another
process records every sample's simulated time ``t`` and its arrival time (CLOCK_MONOTONIC,
system-wide). The tick rate of a window is the number of ticks its samples span,
``(t_last - t_first) / dt + 1``, over the window's wall time: a sample dropped by the DROP
publisher does not count as a lost tick. Phases, in this order:

1. ``idle``: nothing happens;
2. ``hostile``: `--loads` loads from one client, cycling through the campaign's skills
   (billion laughs, the 28-primitive done_when bomb, n_basis 10^7, a 10 MB and a 512 KB
   description); every reply must be an error naming the case's limit;
3. ``idle`` again;
4. ``clients``: `--clients` clients, each looping load (reach.yaml) / start / stop;
5. ``idle`` again;
6. ``body``: one client sends, back to back, ``status`` queries with a 3.8 MB body of
   330 000 keys, and ``load`` queries with the same body and with a 1.9 M-element list, under
   the load byte limit (each must be refused ``too_large`` naming its limit), then ``idle``;
7. ``stopped``: a subscriber of state, events and tf in another process is SIGSTOPped while
   events flow (a paused skill gets 50 ``event`` commands a second), then ``idle``;
8. ``idleconn``: 150 TCP connections to the daemon's port that never speak, renewed every
   5 s; a fresh client connects every second and its time to its first state sample is
   printed; then ``idle``.

`--phases` picks among ``hostile, clients, petri, body, stopped, idleconn, logs`` (issue 24's target:
during body, stopped and idleconn the rate within 5 % of idle, status answered within 50 ms).
9. ``logs`` (issue 24 item 8): every log tool (``log info``, ``log recover``, ``replay``,
   ``replay --resim``) on every hostile MCAP file of ``tests/log_abuse_cases.py`` (decompression
   bombs, 39 M messages in a 147 KB chunk, fake record headers, a sparse 10 GiB file, a record
   claiming 2**63 B, ...), `--log-repeats` times each, as subprocesses beside the daemon: wall
   time (median, p10, p90), peak RSS (``wait4``), exit status and whether the message names the
   case's limit or damage; the floor is the same tool on a real run log (``skills/reach.yaml``,
   4035 messages) in the same run. Target: every tool ends within 10 s and 512 MB with its
   located message;
   then ``idle``.

``--logs-only`` runs the ``logs`` phase alone, without a daemon.
10. ``petri``: `--petri` loads of a 3000-place fork/join Petri net (72 KB, within every limit;
   issue 24), started by the first and hot-swapped by the others; target: rate within 5 % of
   idle and status answered within 50 ms;
    then ``idle``.

``--property N`` instead sends N generated command sequences (tests/command_strategies.py:
loads carrying absurd values, swaps, sets, starts) and prints how many replies were
successes, located errors, ``internal`` or unlocated errors, and whether the daemon exited
(it is restarted then, and counted); target: 0 exits, 0 internal replies.

A sixth client, in a process of its own, asks ``status`` 5 times a second throughout: its reply latency per phase
shows whether a load ever blocks it, and it reads the daemon's overrun count. Printed: per
phase the mean rate over the phase, the median and p10/p90 of 1 s windows, the ratio of the
median to the idle median (target: >= 0.98), overruns per second, the CPU the daemon and its
skill checker took per second (from /proc), status latency (median, p99, max), the hostile
replies, and the tracebacks in the daemon's stderr (target 0). Saved: ``runs/abuse/abuse.json`` and ``abuse.png`` (rate over time).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "tests"))

from abuse_cases import HOSTILE, fork_join  # noqa: E402
from log_abuse_cases import CASES as LOG_CASES, run_tool, tools as log_tools  # noqa: E402

from motorik.runtime.io import CommandError, call, endpoint, free_port, open_session  # noqa: E402

DT = 1e-3

SUBSCRIBER = r"""
import sys, time, orjson
from motorik.runtime.io import open_session
wall, sim = [], []
def on(sample):
    wall.append(time.monotonic_ns())
    sim.append(orjson.loads(sample.payload.to_bytes())["t"])
with open_session(connect=sys.argv[1]) as s:
    sub = s.declare_subscriber("motorik/panda/state", on)
    print("ready", flush=True)
    sys.stdin.read()
    sub.undeclare()
sys.stdout.write(orjson.dumps({"wall": wall, "sim": sim}).decode())
"""


def start_daemon(log_dir: str, port: int, rt_priority: int | None = None, quiet: bool = False) -> subprocess.Popen:
    extra = (["--rt-priority", str(rt_priority)] if rt_priority else []) + (["-q"] if quiet else [])
    proc = subprocess.Popen([sys.executable, "-m", "motorik.runtime.cli", "daemon", "--listen", endpoint(port),
                             "--skills", os.path.join(ROOT, "skills"), "--log-dir", log_dir, *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    proc.stdout.readline()
    return proc


def wait_ready(session, timeout=60.0) -> None:
    deadline = time.monotonic() + timeout
    while True:
        try:
            call(session, "panda", "status", timeout=1.0)
            return
        except CommandError:
            if time.monotonic() > deadline:
                raise


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process [s] (all its threads); 0 for one that has exited meanwhile."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def children(pid: int) -> list[int]:
    out = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/children") as f:
            out += [int(x) for x in f.read().split()]
    return out


STATUS_POLLER = r"""
import sys, threading, time
from motorik.runtime.io import CommandError, call, open_session
stop = threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
with open_session(connect=sys.argv[1]) as s:
    print("ready", flush=True)
    while not stop.is_set():
        t0 = time.monotonic_ns()
        try:
            st = call(s, "panda", "status", timeout=10.0)
            ok, overruns, t_sim = 1, st["overruns"], st["t"]
        except CommandError:
            ok, overruns, t_sim = 0, -1, float("nan")
        print(t0, time.monotonic_ns() - t0, ok, overruns, t_sim, flush=True)
        stop.wait(0.2)
"""


class StatusPoller(threading.Thread):
    """The sixth client: ``status`` 5 times a second from a process of its own (a thread of
    this one measured this process's GIL too: the idleconn phase's sessions opened here held
    it); ``samples`` are (t0 ns CLOCK_MONOTONIC, latency ns, ok, overruns, t)."""

    def __init__(self, ep: str):
        super().__init__(daemon=True)
        self.samples, self.stop = [], threading.Event()
        self.proc = subprocess.Popen([sys.executable, "-c", STATUS_POLLER, ep], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)
        self.proc.stdout.readline()

    def run(self):
        threading.Thread(target=lambda: (self.stop.wait(), self.proc.stdin.close()), daemon=True).start()
        for line in self.proc.stdout:
            t0, dt, ok, overruns, t_sim = line.split()
            self.samples.append((int(t0), int(dt), bool(int(ok)), int(overruns), float(t_sim)))
        self.proc.wait()


def hostile_phase(session, n: int) -> list[dict]:
    from tqdm import tqdm

    names = sorted(HOSTILE)
    texts = {k: HOSTILE[k][0]() for k in names}  # made once: the bench measures the daemon, not us
    out = []
    for i in tqdm(range(n), desc="hostile loads", unit="load", leave=False):
        case = names[i % len(names)]
        t0 = time.monotonic()
        try:
            call(session, "panda", "load", {"yaml": texts[case]}, timeout=60.0)
            code, msg = "accepted", ""
        except CommandError as exc:
            code, msg = exc.code, str(exc)
        out.append({"case": case, "code": code, "names_limit": HOSTILE[case][1] in msg,
                    "seconds": time.monotonic() - t0, "message": msg[:200]})
    return out


def petri_phase(session, n: int, places: int = 3000) -> dict:
    """`n` loads of a `places`-place fork/join: the first starts it, the others hot-swap it."""
    text = fork_join(places)
    seconds, codes = [], {}
    for i in range(n):
        t0 = time.monotonic()
        try:
            call(session, "panda", "load", {"yaml": text, "start": i == 0}, timeout=120.0)
            code = "ok"
        except CommandError as exc:
            code = exc.code
        seconds.append(time.monotonic() - t0)
        codes[code] = codes.get(code, 0) + 1
    return {"n": n, "places": places, "bytes": len(text), "codes": codes, "seconds": seconds}


def clients_phase(endpoint_: str, n_clients: int, seconds: float) -> dict:
    counts = {"ok": 0, "error": 0}
    lock = threading.Lock()
    end = time.monotonic() + seconds

    def client():
        with open_session(connect=endpoint_) as s:
            while time.monotonic() < end:
                for verb, body in (("load", {"path": "reach.yaml"}), ("start", {}), ("stop", {})):
                    try:
                        call(s, "panda", verb, body, timeout=30.0)
                        key = "ok"
                    except CommandError:
                        key = "error"  # e.g. start while another client's load stopped the run: a conflict
                    with lock:
                        counts[key] += 1

    threads = [threading.Thread(target=client) for _ in range(n_clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return counts


def big_status_body(keys: int = 330_000) -> bytes:
    """~3.8 MB of a JSON object with `keys` keys (under the 4 MiB byte limit)."""
    return b"{" + b",".join(b'"k%06d":1' % i for i in range(keys)) + b"}"


def body_phase(session, seconds: float) -> dict:
    """Back-to-back hostile bodies; every reply must be ``too_large`` naming its limit."""
    import zenoh

    bodies = [("status", big_status_body()), ("load", big_status_body()),
              ("load", b'{"yaml": "x", "a": [' + b"0," * 1_900_000 + b"0]}")]  # the 1.9 M-element list
    out = {"sent": 0, "too_large_naming_limit": 0, "other": []}
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for verb, body in bodies:
            replies = list(session.get(f"motorik/panda/cmd/{verb}", payload=body, timeout=10.0))
            out["sent"] += 1
            err = replies[0].err if replies else None
            doc = json.loads(err.payload.to_bytes()) if err is not None else {}
            if doc.get("code") == "too_large" and "motorik.runtime.io." in doc.get("message", ""):
                out["too_large_naming_limit"] += 1
            else:
                out["other"].append(str(doc)[:200] if doc else "no error reply")
    del zenoh
    return out


BODY_ATTACKER = r"""
import json, os, sys
sys.path.insert(0, sys.argv[3])
os.nice(int(sys.argv[2]))
import abuse
from motorik.runtime.io import open_session
with open_session(connect=sys.argv[1]) as s:
    print(json.dumps(abuse.body_phase(s, float(sys.argv[4]))))
"""


def body_phase_niced(ep: str, seconds: float, nice: int) -> dict:
    """`body_phase` from a process of its own at niceness `nice` (``--attacker-nice``)."""
    out = subprocess.run([sys.executable, "-c", BODY_ATTACKER, ep, str(nice), os.path.dirname(os.path.abspath(__file__)),
                          str(seconds)], capture_output=True, text=True, timeout=seconds + 120)
    return {**json.loads(out.stdout.strip().splitlines()[-1]), "attacker_nice": nice}


STOPPED_SUBSCRIBER = r"""
import sys, time
from motorik.runtime.io import open_session
with open_session(connect=sys.argv[1]) as s:
    subs = [s.declare_subscriber(f"motorik/panda/{k}", lambda sample: time.sleep(0.01)) for k in ("state", "events", "tf")]
    print("ready", flush=True)
    sys.stdin.read()
"""


def stopped_phase(session, ep: str, seconds: float) -> dict:
    """A subscriber of state/events/tf that is SIGSTOPped while a paused skill gets 50 events/s."""
    import signal as sig

    for verb, body in (("load", {"path": "reach.yaml", "start": True}), ("pause", {})):
        call(session, "panda", verb, body, timeout=30.0)
    victim = subprocess.Popen([sys.executable, "-c", STOPPED_SUBSCRIBER, ep], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    victim.stdout.readline()
    time.sleep(1.0)
    os.kill(victim.pid, sig.SIGSTOP)
    sent = failed = 0
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            try:
                call(session, "panda", "event", {"name": f"ping{sent}"}, timeout=5.0)
            except CommandError:
                failed += 1
            sent += 1
            time.sleep(0.02)
    finally:
        os.kill(victim.pid, sig.SIGKILL)
        victim.wait()
        call(session, "panda", "stop", {}, timeout=30.0)
    return {"events_sent": sent, "event_commands_failed": failed}


def idleconn_phase(port: int, ep: str, seconds: float, n: int = 150, renew: float = 5.0) -> dict:
    """`n` TCP connections that never speak, renewed every `renew` s; a fresh client each
    second measures its connect-to-first-state time."""
    import socket

    socks: list = []
    stop = threading.Event()

    def attacker():
        while not stop.is_set():
            for c in socks:
                c.close()
            socks.clear()
            for _ in range(n):
                c = socket.create_connection(("127.0.0.1", port), timeout=2.0)
                socks.append(c)
            stop.wait(renew)
        for c in socks:
            c.close()

    t = threading.Thread(target=attacker, daemon=True)
    t.start()
    firsts = []
    end = time.monotonic() + seconds
    try:
        time.sleep(0.5)
        while time.monotonic() < end:
            t0 = time.monotonic()
            got = threading.Event()
            with open_session(connect=ep) as s:
                sub = s.declare_subscriber("motorik/panda/state", lambda _s: got.set())
                ok = got.wait(15.0)
                sub.undeclare()
            firsts.append(time.monotonic() - t0 if ok else float("inf"))
            time.sleep(max(0.0, 1.0 - (time.monotonic() - t0)))
    finally:
        stop.set()
        t.join()
    f = np.asarray(firsts)
    return {"clients": len(f), "first_state_s_median": float(np.median(f)) if len(f) else None,
            "first_state_s_max": float(f.max()) if len(f) else None, "no_state_within_15_s": int(np.isinf(f).sum())}


def logs_phase(repeats: int) -> dict:
    """Every log tool on every hostile MCAP case and on a real run log (the floor), `repeats` times each.

    Returns ``{case: {tool: {"seconds": [...], "rss_mb": [...], "rc": [...], "located": [...]}}}``."""
    from pathlib import Path

    from tqdm import tqdm

    from motorik.runtime.service.run_session import run_skill_file

    work = Path(tempfile.mkdtemp(prefix="abuse-mcap-"))
    files = {"floor": work / "reach.mcap"}
    run_skill_file(os.path.join(ROOT, "skills", "reach.yaml"), fast=True, bus=False, log_path=str(files["floor"]))
    for case, (make, _) in LOG_CASES.items():
        files[case] = work / f"{case}.mcap"
        make(files[case])
    out: dict = {}
    jobs = [(case, tool) for case in files for tool in ("info", "recover", "replay", "resim")]
    for case, tool in tqdm(jobs * repeats, desc="log tools", unit="run", leave=False):
        args = log_tools(files[case], free_port())[tool]
        for p in work.glob("*.recovered.mcap"):
            p.unlink()
        r = run_tool(args, timeout=120.0)
        words = "identical" if case == "floor" and tool == "resim" else (
            "" if case == "floor" else LOG_CASES[case][1])
        row = out.setdefault(case, {}).setdefault(tool, {"seconds": [], "rss_mb": [], "rc": [], "located": [],
                                                         "tracebacks": 0, "message": ""})
        text = r["out"] + r["err"]
        row["seconds"].append(r["seconds"])
        row["rss_mb"].append(r["rss_mb"])
        row["rc"].append(r["rc"] if not r["killed"] else "killed")
        row["located"].append(words in text)
        row["tracebacks"] += text.count("Traceback")
        row["message"] = text.strip().splitlines()[-1][:160] if text.strip() else ""
    for p in work.iterdir():
        p.unlink()
    work.rmdir()
    return out


def print_logs(logs: dict) -> bool:
    """The logs phase's table; whether every hostile case met the target (10 s, 512 MB, located, no traceback)."""
    print("log tools on hostile MCAP files (wall s: median [p10, p90], ratio of the median to the same tool on "
          "the floor log; peak RSS MB; exit status; message names the limit/damage):")
    print(f"  {'case':14s} {'tool':8s} {'median':>7s} {'p10':>6s} {'p90':>6s} {'ratio':>6s} {'RSS MB':>7s} "
          f"{'exit':>6s} located")
    ok = True
    floor = {t: float(np.median(r["seconds"])) for t, r in logs["floor"].items()}
    for case, by_tool in logs.items():
        for tool, r in by_tool.items():
            sec = np.asarray(r["seconds"])
            rcs = sorted({str(x) for x in r["rc"]})
            located = all(r["located"])
            print(f"  {case:14s} {tool:8s} {np.median(sec):7.2f} {np.percentile(sec, 10):6.2f} "
                  f"{np.percentile(sec, 90):6.2f} {np.median(sec) / floor[tool]:6.2f} {max(r['rss_mb']):7.0f} "
                  f"{','.join(rcs):>6s} {'yes' if located else 'NO'}{'' if not r['tracebacks'] else ' TRACEBACK'}")
            if case != "floor":
                ok &= bool(sec.max() <= 10.0 and max(r["rss_mb"]) <= 512 and located and not r["tracebacks"])
    hostile = [(max(r["seconds"]), max(r["rss_mb"])) for c, t in logs.items() if c != "floor" for r in t.values()]
    print(f"target (every tool on every hostile file ends within 10 s and 512 MB, its message located, no "
          f"traceback): {'met' if ok else 'NOT met'} (slowest run {max(h[0] for h in hostile):.2f} s, largest "
          f"peak RSS {max(h[1] for h in hostile):.0f} MB)")
    return ok


def window_rates(wall_ns: np.ndarray, sim: np.ndarray, a: int, b: int, width: float = 1.0) -> list[float]:
    rates = []
    w = int(width * 1e9)
    for s in range(a, b - w + 1, w):
        m = (wall_ns >= s) & (wall_ns < s + w)
        if m.sum() >= 2:
            ticks = round((sim[m].max() - sim[m].min()) / DT) + 1
            rates.append(ticks / width)
    return rates


def phase_rate(wall_ns, sim, a, b) -> float:
    m = (wall_ns >= a) & (wall_ns < b)
    if m.sum() < 2:
        return float("nan")
    return (round((sim[m].max() - sim[m].min()) / DT)) / ((wall_ns[m].max() - wall_ns[m].min()) / 1e9)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--idle", type=float, default=8.0, help="seconds of each idle phase")
    ap.add_argument("--loads", type=int, default=100)
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--clients-seconds", type=float, default=10.0)
    ap.add_argument("--petri", type=int, default=20, help="loads of the 3000-place fork/join")
    ap.add_argument("--property", type=int, default=0, metavar="N",
                    help="run N generated command sequences instead of the phases (issue 24)")
    ap.add_argument("--max-seconds", type=float, default=None,
                    help="--property: stop after this many seconds (and say how many sequences ran)")
    ap.add_argument("--rt-priority", type=int, default=None, metavar="P",
                    help="run the daemon's loop under SCHED_FIFO P (needs root/CAP_SYS_NICE): other work on the "
                         "host then cannot take its core, and what is left is the daemon's own contention")
    ap.add_argument("--phases", default="hostile,clients,petri,body,stopped,idleconn,logs",
                    help="comma-separated attacks, each followed by an idle phase")
    ap.add_argument("--attack-seconds", type=float, default=10.0, help="seconds of each body/stopped/idleconn phase")
    ap.add_argument("--attacker-nice", type=int, default=None, metavar="N",
                    help="send the body phase's bodies from a process at nice N (19: as if from another machine, "
                         "whose CPU is not this one's); default: from this process, at its priority")
    ap.add_argument("--log-repeats", type=int, default=3, help="runs of each log tool on each hostile MCAP file")
    ap.add_argument("--logs-only", action="store_true", help="only the log tools on hostile MCAP files (no daemon)")
    ap.add_argument("--out", default=os.path.join(ROOT, "runs", "abuse"))
    args = ap.parse_args()
    wanted = [p for p in args.phases.split(",") if p]
    unknown = set(wanted) - {"hostile", "clients", "petri", "body", "stopped", "idleconn", "logs"}
    if unknown:
        ap.error(f"--phases: unknown {sorted(unknown)}")
    os.makedirs(args.out, exist_ok=True)
    if args.property:
        return property_mode(args)
    if args.logs_only:
        print(f"bench/abuse.py --logs-only: python {platform.python_version()}, {os.cpu_count()} cores, load average "
              f"{os.getloadavg()[0]:.1f} at the start")
        logs = logs_phase(args.log_repeats)
        print_logs(logs)
        print(f"load average {os.getloadavg()[0]:.1f} at the end (other work on the host makes times noisy)")
        with open(os.path.join(args.out, "abuse_logs.json"), "w") as f:
            json.dump(logs, f, indent=1)
        return 0
    port = free_port()
    ep = endpoint(port)
    logs = tempfile.mkdtemp(prefix="abuse-logs-")
    daemon = start_daemon(logs, port, args.rt_priority)
    session = open_session(connect=ep)
    sub = None
    try:
        wait_ready(session)
        time.sleep(2.0)  # the skill checker's worker finishes importing
        sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, ep], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               text=True)
        sub.stdout.readline()
        poller = StatusPoller(ep)
        poller.start()
        marks = []

        cpu = []  # (phase, daemon CPU s, worker CPU s)
        worker = [p for p in children(daemon.pid)]

        def phase(name, fn):
            c0 = (cpu_seconds(daemon.pid), sum(cpu_seconds(p) for p in worker))
            a = time.monotonic_ns()
            result = fn()
            marks.append((name, a, time.monotonic_ns()))
            c1 = (cpu_seconds(daemon.pid), sum(cpu_seconds(p) for p in worker if os.path.exists(f"/proc/{p}")))
            cpu.append((name, c1[0] - c0[0], c1[1] - c0[1], (marks[-1][2] - a) / 1e9))
            return result

        attacks = {"hostile": lambda: hostile_phase(session, args.loads),
                   "clients": lambda: clients_phase(ep, args.clients, args.clients_seconds),
                   "body": lambda: (body_phase(session, args.attack_seconds) if args.attacker_nice is None
                                    else body_phase_niced(ep, args.attack_seconds, args.attacker_nice)),
                   "stopped": lambda: stopped_phase(session, ep, args.attack_seconds),
                   "idleconn": lambda: idleconn_phase(port, ep, args.attack_seconds),
                   "logs": lambda: logs_phase(args.log_repeats),
                   "petri": lambda: petri_phase(session, args.petri)}
        results = {}
        phase("idle", lambda: time.sleep(args.idle))
        for name in wanted:
            results[name] = phase(name, attacks[name])
            if name == "petri":
                call(session, "panda", "stop", timeout=10.0)
            phase("idle", lambda: time.sleep(args.idle))
        hostile, clients, log_results = results.get("hostile", []), results.get("clients"), results.get("logs")
        petri = results.get("petri")
        poller.stop.set()
        poller.join()
        sub.stdin.close()
        rec = json.loads(sub.stdout.read())
    finally:
        session.close()
        daemon.terminate()
        try:
            daemon.wait(timeout=30)
        except subprocess.TimeoutExpired:
            daemon.kill()
        if sub is not None and sub.poll() is None:
            sub.kill()
    err = daemon.stderr.read()
    with open(os.path.join(args.out, "daemon-stderr.txt"), "w") as f:  # what a traceback count points at
        f.write(err)
    wall, sim = np.asarray(rec["wall"], dtype=np.int64), np.asarray(rec["sim"])
    rows = {}
    for name, a, b in marks:
        r = rows.setdefault(name, {"windows": [], "spans": []})
        r["windows"] += window_rates(wall, sim, a, b)
        r["spans"].append((a, b))
    status = np.array(poller.samples, dtype=float)
    summary = {}
    for name, r in rows.items():
        ticks = wall_s = 0.0
        for a, b in r["spans"]:
            m = (wall >= a) & (wall < b)
            if m.sum() >= 2:
                ticks += round((sim[m].max() - sim[m].min()) / DT)
                wall_s += (wall[m].max() - wall[m].min()) / 1e9
        in_phase = np.zeros(len(status), bool)
        for a, b in r["spans"]:
            in_phase |= (status[:, 0] >= a) & (status[:, 0] < b)
        lat = status[in_phase, 1] / 1e6
        over = status[in_phase & (status[:, 3] >= 0)]
        overruns_per_s = float((over[-1, 3] - over[0, 3]) / ((over[-1, 0] - over[0, 0]) / 1e9)) if len(over) > 1 else 0.0
        # the daemon's own clock: simulated time its status reports against when we asked
        clock_ticks = clock_wall = 0.0
        for a, b in r["spans"]:
            sp = status[(status[:, 0] >= a) & (status[:, 0] < b) & (status[:, 2] == 1)]
            if len(sp) > 1:
                clock_ticks += (sp[-1, 4] - sp[0, 4]) / DT
                clock_wall += (sp[-1, 0] - sp[0, 0]) / 1e9
        spent = [c for c in cpu if c[0] == name]
        w = np.asarray(r["windows"])
        summary[name] = {"mean_hz": ticks / wall_s if wall_s else float("nan"), "windows": len(w),
                         "overruns_per_s": overruns_per_s,
                         "clock_hz": clock_ticks / clock_wall if clock_wall else float("nan"),
                         "daemon_cpu_per_s": sum(c[1] for c in spent) / sum(c[3] for c in spent),
                         "worker_cpu_per_s": sum(c[2] for c in spent) / sum(c[3] for c in spent),
                         "median_hz": float(np.median(w)) if len(w) else float("nan"),
                         "p10_hz": float(np.percentile(w, 10)) if len(w) else float("nan"),
                         "p90_hz": float(np.percentile(w, 90)) if len(w) else float("nan"),
                         "status_ms": {"n": int(len(lat)), "median": float(np.median(lat)) if len(lat) else None,
                                       "p99": float(np.percentile(lat, 99)) if len(lat) else None,
                                       "max": float(lat.max()) if len(lat) else None,
                                       "failed": int((status[in_phase, 2] == 0).sum())}}
    # the steady rate: the median of the 1 s windows. The mean over a phase counts a burst of
    # samples buffered at the subscriber's start (idle's mean read 1221 Hz against a 1000 Hz
    # median on a quiet machine, and made every other phase look 19 % slow)
    idle = summary["idle"]["median_hz"]
    idle_clock = summary["idle"]["clock_hz"]
    for name, s in summary.items():
        s["ratio_to_idle"] = s["median_hz"] / idle
        s["clock_ratio_to_idle"] = s["clock_hz"] / idle_clock
    tracebacks = err.count("Traceback")
    by_case = {}
    for h in hostile:
        c = by_case.setdefault(h["case"], {"n": 0, "refused_naming_limit": 0, "accepted": 0, "codes": set(),
                                            "seconds": []})
        c["n"] += 1
        c["refused_naming_limit"] += int(h["code"] != "accepted" and h["names_limit"])
        c["accepted"] += int(h["code"] == "accepted")
        c["codes"].add(h["code"])
        c["seconds"].append(h["seconds"])
    import importlib.metadata as md

    print(f"bench/abuse.py: daemon at 1 kHz (real time, logging on"
          f"{f', loop under SCHED_FIFO {args.rt_priority}' if args.rt_priority else ''}), python {platform.python_version()}, "
          f"eclipse-zenoh {md.version('eclipse-zenoh')}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.1f} at the end (other work on the host makes rates noisy)")
    print("subscriber: ticks its samples span per wall second (mean over the phase; 1 s windows: median, p10, p90);"
          "\nclock: the daemon's simulated time in its status replies per wall second; ratios: to the idle phases")
    print(f"{'phase':9s} {'mean Hz':>8s} {'median':>8s} {'p10':>8s} {'p90':>8s} {'ratio':>6s} {'n':>4s} "
          f"{'clock Hz':>8s} {'ratio':>6s} {'overrun/s':>9s} {'CPU daemon':>10s} {'worker':>6s}   "
          f"status ms: median   p99    max  failed")
    for name, s in summary.items():
        st = s["status_ms"]
        print(f"{name:9s} {s['mean_hz']:8.1f} {s['median_hz']:8.1f} {s['p10_hz']:8.1f} {s['p90_hz']:8.1f} "
              f"{s['ratio_to_idle']:6.3f} {s['windows']:4d} {s['clock_hz']:8.1f} {s['clock_ratio_to_idle']:6.3f} "
              f"{s['overruns_per_s']:9.1f} {s['daemon_cpu_per_s']:10.2f} "
              f"{s['worker_cpu_per_s']:6.2f}   {st['median'] or float('nan'):17.1f} "
              f"{st['p99'] or float('nan'):6.1f} {st['max'] or float('nan'):6.1f} {st['failed']:6d}")
    print("(CPU: seconds of CPU per second of the phase; the loop alone spins about one core in real time)")
    print("hostile loads (case: refused naming its limit / n, codes, reply seconds median [max]):")
    for case, c in by_case.items():
        print(f"  {case:18s} {c['refused_naming_limit']:3d}/{c['n']:<3d} {sorted(c['codes'])} "
              f"{np.median(c['seconds']):.3f} [{max(c['seconds']):.3f}]")
    print(f"clients phase: {clients}; daemon stderr tracebacks: {tracebacks}")
    if log_results is not None:
        print_logs(log_results)
    for name in ("body", "stopped", "idleconn"):
        if name in results:
            print(f"{name} phase: {results[name]}")
    old17 = [p for p in ("hostile", "clients") if p in summary]
    if old17:
        ok = all(min(summary[p]["ratio_to_idle"], summary[p]["clock_ratio_to_idle"]) >= 0.98 for p in old17)
        print(f"target (issue 17: rate >= 98 % of idle during {' and '.join(old17)}, 0 tracebacks, every hostile load "
              f"refused naming its limit): {'met' if ok and not tracebacks and all(c['refused_naming_limit'] == c['n'] for c in by_case.values()) else 'NOT met'}")
    for name in [p for p in ("body", "stopped", "idleconn") if p in summary]:
        s = summary[name]
        st = s["status_ms"]
        met = (min(s["ratio_to_idle"], s["clock_ratio_to_idle"]) >= 0.95 and st["max"] is not None and st["max"] <= 50.0
               and not st["failed"])
        print(f"target (issue 24, {name}: rate within 5 % of idle ({s['ratio_to_idle']:.3f}, clock {s['clock_ratio_to_idle']:.3f}), "
              f"every status within 50 ms (max {st['max'] or float('nan'):.1f} ms, {st['failed']} failed)): "
              f"{'met' if met else 'NOT met'}")
    if petri is not None:
        s, sec = summary["petri"], np.asarray(petri["seconds"])
        print(f"petri phase: {petri['n']} loads of a {petri['places']}-place fork/join ({petri['bytes'] / 1e3:.0f} KB), "
              f"replies {petri['codes']}, load reply s median {np.median(sec):.2f} p10 {np.percentile(sec, 10):.2f} "
              f"p90 {np.percentile(sec, 90):.2f}; rate {s['ratio_to_idle']:.3f} of idle (clock {s['clock_ratio_to_idle']:.3f}), "
              f"status max {s['status_ms']['max'] or float('nan'):.1f} ms; target (>= 0.95 of idle, status <= 50 ms): "
              f"{'met' if min(s['ratio_to_idle'], s['clock_ratio_to_idle']) >= 0.95 and (s['status_ms']['max'] or 1e9) <= 50 else 'NOT met'}")
    for c in by_case.values():
        c["codes"] = sorted(c["codes"])
    with open(os.path.join(args.out, "abuse.json"), "w") as f:
        json.dump({"summary": summary, "hostile": by_case, "clients": clients, "tracebacks": tracebacks,
                   "logs": log_results, "petri": petri,
                   "attacks": {k: v for k, v in results.items() if k not in ("hostile", "clients", "logs", "petri")},
                   "args": vars(args)}, f, indent=1)
    plot(wall, sim, marks, os.path.join(args.out, "abuse.png"))
    return 0


def plot(wall, sim, marks, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t0 = wall.min()
    edges = np.arange(t0, wall.max(), int(0.25e9))
    rates = []
    for s in edges:
        m = (wall >= s) & (wall < s + int(0.25e9))
        rates.append((round((sim[m].max() - sim[m].min()) / DT) + 1) / 0.25 if m.sum() >= 2 else np.nan)
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot((edges - t0) / 1e9, rates, lw=0.8)
    colors = {"idle": "0.9", "hostile": "#fdd", "clients": "#ddf", "body": "#fdb", "stopped": "#dfd", "idleconn": "#ddd", "logs": "#dfd", "petri": "#efd"}
    for name, a, b in marks:
        ax.axvspan((a - t0) / 1e9, (b - t0) / 1e9, color=colors[name], zorder=0)
        ax.text((a - t0) / 1e9, 10, name, fontsize=8)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("ticks per second (0.25 s windows)")
    ax.set_ylim(0, 1100)
    ax.set_title("bench/abuse.py: the daemon's loop rate under attack, against idle", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


class _OutOfTime(Exception):
    """--max-seconds passed: ends the generated run (Hypothesis re-raises it as it is)."""


def property_mode(args) -> int:
    """``--property N``: N generated sequences against one daemon (restarted if it exits)."""
    from hypothesis import HealthCheck, Phase, given, settings

    from command_strategies import judge, send, sequences

    logs = tempfile.mkdtemp(prefix="abuse-property-")
    port = free_port()
    ep = endpoint(port)
    state = {"daemon": start_daemon(logs, port, args.rt_priority, quiet=True), "exits": 0, "sequences": 0,
             "commands": 0, "ok": 0, "located": 0, "internal": 0, "unlocated": 0, "busy": 0, "examples": []}
    session = open_session(connect=ep)
    wait_ready(session)
    t_start = time.monotonic()
    stderr_parts: list[str] = []

    @settings(max_examples=args.property, deadline=None, database=None, derandomize=True, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(seq=sequences)
    def one(seq):
        if args.max_seconds is not None and time.monotonic() - t_start > args.max_seconds:
            raise _OutOfTime  # generating the examples left only to skip them took minutes
        state["sequences"] += 1
        for verb, body in seq:
            _, exc = send(session, verb, body, timeout=60.0)
            state["commands"] += 1
            bad = judge(verb, exc)
            if exc is None:
                state["ok"] += 1
            elif exc.code in ("busy", "timeout"):
                state["busy"] += 1
            elif bad:
                state["internal" if exc.code == "internal" else "unlocated"] += 1
                if len(state["examples"]) < 5:
                    state["examples"].append(bad[:300])
            else:
                state["located"] += 1
            if state["daemon"].poll() is not None:  # it exited: count, keep its stderr, start another
                state["exits"] += 1
                stderr_parts.append(state["daemon"].stderr.read())
                state["daemon"] = start_daemon(logs, port, args.rt_priority, quiet=True)
                wait_ready(session)
                break
        if state["sequences"] % 500 == 0:
            print(f"  {state['sequences']} sequences, {state['commands']} commands, {time.monotonic() - t_start:.0f} s: "
                  f"exits {state['exits']}, internal {state['internal']}, unlocated {state['unlocated']}", flush=True)

    try:
        one()
    except _OutOfTime:
        pass
    finally:
        session.close()
        d = state["daemon"]
        d.terminate()
        try:
            d.wait(timeout=30)
        except subprocess.TimeoutExpired:
            d.kill()
        stderr_parts.append(d.stderr.read())
    err = "".join(stderr_parts)
    with open(os.path.join(args.out, "property-stderr.txt"), "w") as f:
        f.write(err)
    print(f"bench/abuse.py --property: {state['sequences']} generated sequences, {state['commands']} commands in "
          f"{time.monotonic() - t_start:.0f} s against a daemon on {ep} (real time, logging on), {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f} at the end")
    print(f"  replies: ok {state['ok']}, located errors {state['located']}, busy/timeout {state['busy']}, "
          f"internal {state['internal']}, unlocated {state['unlocated']}")
    print(f"  daemon exits: {state['exits']}; tracebacks in its stderr: {err.count('Traceback')}")
    for e in state["examples"]:
        print("  e.g.", e)
    met = state["exits"] == 0 and state["internal"] == 0 and err.count("Traceback") == 0
    print(f"target (0 exits, 0 internal replies over >= 10 000 sequences): "
          f"{'met' if met and state['sequences'] >= 10_000 else 'NOT met' if not met else 'met for ' + str(state['sequences'])}")
    with open(os.path.join(args.out, "property.json"), "w") as f:
        json.dump({k: v for k, v in state.items() if k != "daemon"}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
