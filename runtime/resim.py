"""``motorik replay --resim``: re-run a logged skill from its logged initial state and compare.

A motorik run is deterministic (the wall clock never enters the computation), so re-running
the skill source stored in the log's metadata, on the same robot, with the same config and
initial posture, in fast mode, must reproduce every logged state record exactly: the
largest difference is 0.0 for a deterministic run. Anything else means the log came from
a different code version, a real robot, or a run with external commands.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from .mcap_log import METADATA_NAME, read_messages
from .schemas import WireError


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


def run_metadata(skill, config, q0) -> dict:
    """The metadata a run log needs so that `resimulate` can re-run it: the skill's source and
    path, the runtime config (dt, metric, realtime) and the initial joint positions (nv,).
    Written by `motorik run` and by the daemon alike; `read_metadata` reads it back."""
    return {"skill_source": skill.source, "skill_path": str(skill.path or ""),
            "config": {"dt": config.dt, "metric": str(config.metric), "realtime": config.realtime},
            "q0": np.asarray(q0, dtype=float).tolist()}


def read_metadata(path) -> dict:
    """The ``motorik`` metadata record of a log, complete or killed (JSON values decoded)."""
    from mcap.reader import NonSeekingReader

    from .mcap_log import TORN_END_ERRORS

    with open(path, "rb") as f:
        try:
            for record in NonSeekingReader(f).iter_metadata():
                if record.name == METADATA_NAME:
                    return _decode(record.metadata)
        except TORN_END_ERRORS:
            pass  # a killed log: the metadata record, written first, was not in it
    raise WireError(f"{path}: no '{METADATA_NAME}' metadata record; not a motorik run log")


def _decode(meta: dict) -> dict:
    out = {}
    for k, v in meta.items():
        try:
            out[k] = json.loads(v)
        except (TypeError, ValueError):
            out[k] = v
    return out


def resimulate(path) -> ResimReport:
    """Re-run the skill logged in ``path`` and compare every logged state record."""
    from motorik.robots import load_robot
    from motorik.tasks import loads_skill

    from .runtime import Runtime, RuntimeConfig

    meta = read_metadata(path)
    for key in ("skill_source", "robot", "config", "q0"):
        if key not in meta:
            raise WireError(f"{path}: metadata has no '{key}'; cannot re-simulate this log")
    robot = load_robot(meta["robot"])
    skill = loads_skill(meta["skill_source"], name=str(meta.get("skill_path") or "<log>"))
    cfg = meta["config"]
    topic = f"motorik/{robot.name}/state"
    logged = [json.loads(m.data) for m in read_messages(path, topics=[topic])]
    if not logged:
        raise WireError(f"{path}: no records on {topic}")
    records = []
    rt = Runtime(skill, robot, config=RuntimeConfig(dt=float(cfg["dt"]), metric=cfg.get("metric", "M^-2")),
                 q0=np.asarray(meta["q0"], dtype=float), on_record=records.append)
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
