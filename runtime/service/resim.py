"""``motorik replay --resim``: re-run a logged skill from its logged initial state and compare.

A motorik run is deterministic (the wall clock never enters the computation), so re-running
the skill source stored in the log's metadata, on the same robot, with the same config and
initial posture, in fast mode, must reproduce every logged state record exactly: the
largest difference is 0.0 for a deterministic run. Anything else means the log came from
a different code version or a real robot: the commands a daemon applied to the run are in
its log (`command_record`) and are applied again at their ticks.

A log of a real-robot run (``motorik run --robot-ip``: its metadata's ``plant`` says
``real``) is re-run on DART from the state the robot started in: the difference is then the
sim-to-real gap (the robot's friction, its other physics, missed cycles), reported as such and
not as a failure (``ResimReport.real``).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, fields

import numpy as np

from motorik.errors import MotorikError

from ..io.errors import WireError
from ..io.wire.keys import Keys
from ..io.log.mcap_log import read_messages
from ..io.log.metadata import read_metadata
from ..loop.config import RuntimeConfig
from ..learning.world_runtime import make_runtime
from .command_record import COMMAND_KIND, Command, CommandReader
from .skill_set import apply_set
from .skill_state import apply_skill_state


@dataclass
class ResimReport:
    """Largest absolute differences between logged and re-simulated records."""

    records: int
    max_dq: float
    max_dqd: float
    max_du: float
    label_mismatches: int
    real: bool = False  # the log is of a real robot: the differences are the sim-to-real gap

    @property
    def max_diff(self) -> float:
        return max(self.max_dq, self.max_dqd, self.max_du)

    @property
    def failed(self) -> bool:
        """A simulated run that did not reproduce (a real robot's log never fails: it has a gap)."""
        return not self.real and (self.max_diff != 0.0 or bool(self.label_mismatches))

    def line(self) -> str:
        if self.real:
            return (f"resim of a real-robot run on DART: {self.records} records compared; sim-to-real gap: max |dq| "
                    f"{self.max_dq:.3g} rad, max |dqd| {self.max_dqd:.3g} rad/s, max |du| {self.max_du:.3g} N m, "
                    f"{self.label_mismatches} mode mismatches")
        return (f"resim: {self.records} records compared; max |dq| {self.max_dq:.3g} rad, max |dqd| {self.max_dqd:.3g} rad/s, "
                f"max |du| {self.max_du:.3g} N m, {self.label_mismatches} mode mismatches -> "
                + ("identical" if self.max_diff == 0.0 and not self.label_mismatches else "DIFFERENT"))


def logged_config(cfg: dict) -> RuntimeConfig:
    """The `RuntimeConfig` a log recorded, for a fast-mode re-run (pacing fields dropped).

    Every field the tick uses comes back as it was written (an array metric as an array);
    a field this version does not know is refused rather than silently ignored."""
    known = {f.name for f in fields(RuntimeConfig)}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise WireError(f"metadata config: unknown field(s) {', '.join(unknown)}; written by another motorik version?",
                        field="config")
    values = {k: v for k, v in cfg.items() if k not in ("realtime", "rt_priority")}
    if isinstance(values.get("metric"), list):
        values["metric"] = np.asarray(values["metric"], dtype=float)
    return RuntimeConfig(**values)


def resimulate(path) -> ResimReport:
    """Re-run the skill logged in ``path`` and compare every logged state record.

    The run restarts as it began: at the logged ``q0``/``qd0`` and simulated time ``t_start``,
    with its graph's time origin ``t0``, the skill's values at the start (``skill_state``) and
    the events then pending; the commands a daemon applied (``command`` events,
    `command_record`) are applied again before the same ticks. A command record this version
    cannot apply is an error naming it, never skipped."""
    from motorik.robots import load_robot
    from motorik.tasks import loads_skill

    meta = read_metadata(path)
    for key in ("skill_source", "robot", "config", "q0"):
        if key not in meta:
            raise WireError(f"{path}: metadata has no '{key}'; cannot re-simulate this log")
    for _ in read_messages(path, topics=[]):  # damage is named before the robot and its world are built
        pass
    robot = load_robot(meta["robot"])
    skill = loads_skill(meta["skill_source"], name=str(meta.get("skill_path") or "<log>"))
    if meta.get("skill_state") is not None:
        apply_skill_state(skill, meta["skill_state"], f"{path}: metadata 'skill_state'")
    cfg = meta["config"]
    keys = Keys(robot.name)
    logged = [_state_record(path, i, m) for i, m in enumerate(read_messages(path, topics=[keys.state]))]
    if not logged:
        raise WireError(f"{path}: no records on {keys.state}")
    commands = _logged_commands(path, keys.events)
    records = []
    q0 = np.asarray(meta["q0"], dtype=float)
    qd0 = np.asarray(meta.get("qd0") or np.zeros_like(q0), dtype=float)
    t_start = float(meta.get("t_start", 0.0))
    rt = make_runtime(skill, robot, config=logged_config(cfg), q0=q0, on_record=records.append)
    rt.sim.set_state(q0, qd0)
    rt.sim.set_time(t_start)
    rt.t0 = float(meta.get("t0", t_start))
    for name in meta.get("pending_events") or ():
        rt.post_event(name)
    # the logged records may be decimated (--state-every); match them by time
    by_t = {round(r["t"], 9): r for r in logged}
    n_ticks = int(round((logged[-1]["t"] - t_start) / rt.config.dt)) + 1
    replay = _Replay(rt, skill, str(path))
    dq = dqd = du = 0.0
    mismatches = compared = 0
    i = 0
    for k in range(n_ticks):
        while i < len(commands) and commands[i].tick <= k:
            replay.apply(commands[i])
            i += 1
        r = rt.tick()
        ref = by_t.get(round(r.t, 9))
        if ref is None:
            continue
        compared += 1
        dq = max(dq, float(np.abs(np.asarray(ref["q"]) - r.q).max()))
        dqd = max(dqd, float(np.abs(np.asarray(ref["qd"]) - r.qd).max()))
        du = max(du, float(np.abs(np.asarray(ref["u"]) - r.u).max()))
        mismatches += ref.get("mode") != r.label
    real = bool((meta.get("plant") or {}).get("real"))
    return ResimReport(compared, dq, dqd, du, mismatches, real=real)


def _state_record(path, i: int, m) -> dict:
    """The logged state record `m` (the `i`-th on its topic) decoded, with the fields a comparison
    reads (``t`` [s]; ``q``, ``qd``, ``u``); a located WireError when it is not one."""
    where = f"{path}: {m.topic} message {i} (log time {m.log_time} ns)"
    try:
        r = json.loads(m.data)
    except ValueError as exc:
        raise WireError(f"{where}: not JSON ({exc}); expected a motorik.State record", field="state") from None
    if not isinstance(r, dict) or not isinstance(r.get("t"), (int, float)) or isinstance(r.get("t"), bool):
        raise WireError(f"{where}: expected a motorik.State object with a number 't' [s]", field="state")
    for k in ("q", "qd", "u"):
        if not isinstance(r.get(k), list):
            raise WireError(f"{where}: field '{k}' is {type(r.get(k)).__name__}, expected a list", field=k)
    return r


def _logged_commands(path, topic: str) -> list[Command]:
    reader = CommandReader(str(path))
    for m in read_messages(path, topics=[topic]):
        ev = json.loads(m.data)
        if ev.get("kind") == COMMAND_KIND:
            reader.add(ev.get("t"), ev.get("message"))
    return reader.finish()


class _Replay:
    """Applies logged commands to a re-simulation's runtime as the daemon applied them."""

    def __init__(self, rt, skill, where: str):
        self.rt, self.skill, self.where = rt, skill, where

    def apply(self, c: Command) -> None:
        from motorik.tasks import loads_skill

        rt, body = self.rt, c.body
        try:
            if c.verb == "set":
                apply_set(self.skill, body)
            elif c.verb == "pause":
                rt.paused = True
            elif c.verb == "resume":
                rt.release()
                rt.paused = False
            elif c.verb == "event":
                rt.post_event(_text(body, "name"))
            elif c.verb == "hold":
                rt.hold(_text(body, "reason"))
            elif c.verb == "load":
                skill = loads_skill(_text(body, "skill_source"), name=str(body.get("skill_path") or "<cmd/load>"))
                rt.swap(skill)
                self.skill = skill
            else:  # CommandReader lets only REPLAYED_VERBS through
                raise WireError(f"verb {c.verb!r} has no replay")
        except MotorikError as exc:
            raise WireError(f"{self.where}: command {c.verb!r} before tick {c.tick} (t={c.t!r} s): {exc}",
                            field="events") from None


def _text(body: dict, name: str) -> str:
    value = body.get(name)
    if not isinstance(value, str):
        raise WireError(f"field {name!r}: expected a string, got {type(value).__name__}")
    return value
