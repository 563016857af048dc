"""``motorik replay --resim``: re-run a logged skill from its logged initial state and compare.

A motorik run is deterministic (the wall clock never enters the computation), so re-running
the skill source stored in the log's metadata, on the same robot, with the same config and
initial posture, in fast mode, must reproduce every logged state record exactly: the
largest difference is 0.0 for a deterministic run. Anything else means the log came from
a different code version, a real robot, or a run with external commands.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, fields

import numpy as np

from ..io.errors import WireError
from ..io.keys import Keys
from ..io.mcap_log import read_messages
from ..io.metadata import read_metadata
from ..loop.config import RuntimeConfig
from ..loop.tick import Runtime


@dataclass
class ResimReport:
    """Largest absolute differences between logged and re-simulated records."""

    records: int
    max_dq: float
    max_dqd: float
    max_du: float
    label_mismatches: int

    @property
    def max_diff(self) -> float:
        return max(self.max_dq, self.max_dqd, self.max_du)

    def line(self) -> str:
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
    """Re-run the skill logged in ``path`` and compare every logged state record."""
    from motorik.robots import load_robot
    from motorik.tasks import loads_skill

    meta = read_metadata(path)
    for key in ("skill_source", "robot", "config", "q0"):
        if key not in meta:
            raise WireError(f"{path}: metadata has no '{key}'; cannot re-simulate this log")
    robot = load_robot(meta["robot"])
    skill = loads_skill(meta["skill_source"], name=str(meta.get("skill_path") or "<log>"))
    cfg = meta["config"]
    topic = Keys(robot.name).state
    logged = [json.loads(m.data) for m in read_messages(path, topics=[topic])]
    if not logged:
        raise WireError(f"{path}: no records on {topic}")
    records = []
    rt = Runtime(skill, robot, config=logged_config(cfg), q0=np.asarray(meta["q0"], dtype=float),
                 on_record=records.append)
    # the logged records may be decimated (--state-every); match them by time
    by_t = {round(r["t"], 9): r for r in logged}
    n_ticks = int(round(logged[-1]["t"] / rt.config.dt)) + 1
    dq = dqd = du = 0.0
    mismatches = compared = 0
    for _ in range(n_ticks):
        r = rt.tick()
        ref = by_t.get(round(r.t, 9))
        if ref is None:
            continue
        compared += 1
        dq = max(dq, float(np.abs(np.asarray(ref["q"]) - r.q).max()))
        dqd = max(dqd, float(np.abs(np.asarray(ref["qd"]) - r.qd).max()))
        du = max(du, float(np.abs(np.asarray(ref["u"]) - r.u).max()))
        mismatches += ref.get("mode") != r.label
    return ResimReport(compared, dq, dqd, du, mismatches)
