"""Wiping a table (skills/wipe_table.yaml): how well the pressing primitive holds its force and path.

Runs the skill in fast mode in its world and, for every tick of the ``wipe`` mode after
``settle`` seconds, records the normal force the table really exerts (the sensor's
noise-free reading), the measured one, the commanded one, and the hand's path in the
table's plane against the primitive's desired path. Prints and saves (CSV + PNG under
``--out``):

* normal force RMS error relative to the command (target: within 10 %),
* in-plane path error (RMS and max) of the hand against the rhythmic primitive's path [m].

Usage: python -m lab.applications.wipe_study [--out runs/wipe_table] [--wipe-time 6]
"""
from __future__ import annotations

import argparse
import csv
import os
from dataclasses import dataclass

import numpy as np

from motorik.runtime.learning.world_runtime import WorldRuntime

SKILL = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "skills", "wipe_table.yaml")

__all__ = ["WipeResult", "run_wipe", "main"]


@dataclass
class WipeResult:
    """What one wipe did. Arrays are per tick of the wipe mode after the settle time."""

    t: np.ndarray  # (T,) [s]
    force_true: np.ndarray  # (T,) [N] normal force of the table on the sponge (noise-free)
    force_meas: np.ndarray  # (T,) [N] as the sensor reads it (noise included)
    force_cmd: np.ndarray  # (T,) [N] the force law's command
    target: float  # [N]
    hand: np.ndarray  # (T, 3) [m]
    desired: np.ndarray  # (T, 3) [m] the primitive's desired position
    path_error: np.ndarray  # (T,) [m] in the plane
    fault: str

    @property
    def force_rms_error(self) -> float:
        """RMS of (true normal force − target) [N]."""
        return float(np.sqrt(np.mean((self.force_true - self.target) ** 2)))

    @property
    def force_rms_relative(self) -> float:
        """`force_rms_error` / target [-] (the 10 % target)."""
        return self.force_rms_error / self.target

    @property
    def path_rms(self) -> float:
        return float(np.sqrt(np.mean(self.path_error ** 2)))


def run_wipe(skill_path: str = SKILL, *, wipe_time: float | None = None, settle: float = 0.5,
             max_duration: float = 20.0) -> WipeResult:
    """Run the wipe skill; ``wipe_time`` [s] shortens its wipe mode (the skill's own by default)."""
    from motorik.robots import load_robot
    from motorik.tasks import loads_skill

    with open(skill_path, encoding="utf-8") as fh:
        text = fh.read()
    if wipe_time is not None:
        text = text.replace("time_in_mode >= 6.0", f"time_in_mode >= {float(wipe_time)}")
    skill = loads_skill(text, name=skill_path)
    robot = load_robot(skill.robot)
    rt = WorldRuntime(skill, robot, on_record=None)
    sensor = None
    rows = []
    t_wipe = None
    for _ in range(int(round(max_duration / rt.config.dt))):
        r = rt.tick()
        if r.label == "wipe":
            w = rt._bound["wipe"]
            sensor = w.sensor
            if t_wipe is None:
                t_wipe = r.t
            if r.t >= t_wipe + settle:
                n = w.n
                rt.model.compute(r.q, r.qd)  # the tick's state (the compiled path does not compute the Python model)
                rows.append((r.t, float(n @ sensor.true_wrench[:3]), w.force_meas, w.force_cmd,
                             *rt.model.position("panda_hand"), *w.constraint.x_d, w.error))
        if r.done or r.fault:
            break
    if not rows:
        raise RuntimeError(f"{skill_path}: the skill never wiped (fault: {rt.fault or 'none'}, last mode {rt.label})")
    a = np.array(rows)
    target = float(rt._bound["wipe"].target)
    return WipeResult(a[:, 0], a[:, 1], a[:, 2], a[:, 3], target, a[:, 4:7], a[:, 7:10], a[:, 10], rt.fault)


def save(result: WipeResult, out: str, command: str) -> list[str]:
    """CSV of the per-tick data and a PNG (force over time; hand path in the plane)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out, exist_ok=True)
    csv_path = os.path.join(out, "wipe_table.csv")
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t_s", "force_true_N", "force_measured_N", "force_command_N", "hand_x_m", "hand_y_m", "hand_z_m",
                    "desired_x_m", "desired_y_m", "desired_z_m", "path_error_m"])
        for i in range(len(result.t)):
            w.writerow([f"{result.t[i]:.4f}", f"{result.force_true[i]:.5f}", f"{result.force_meas[i]:.5f}",
                        f"{result.force_cmd[i]:.5f}", *(f"{v:.6f}" for v in result.hand[i]),
                        *(f"{v:.6f}" for v in result.desired[i]), f"{result.path_error[i]:.6f}"])
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
    ax1.plot(result.t, result.force_meas, lw=0.5, color="0.7", label="measured (noise 0.2 N)")
    ax1.plot(result.t, result.force_true, lw=1.0, label="true normal force")
    ax1.plot(result.t, result.force_cmd, lw=1.0, ls="--", label="commanded")
    ax1.axhline(result.target, color="k", lw=0.5)
    ax1.set(xlabel="t [s]", ylabel="normal force [N]",
            title=f"RMS error {result.force_rms_error:.3f} N ({100 * result.force_rms_relative:.1f} % of {result.target:g} N)")
    ax1.legend(fontsize=8)
    ax2.plot(result.desired[:, 0], result.desired[:, 1], lw=1.0, ls="--", label="primitive")
    ax2.plot(result.hand[:, 0], result.hand[:, 1], lw=1.0, label="hand")
    ax2.set(xlabel="x [m]", ylabel="y [m]", aspect="equal",
            title=f"in-plane path error RMS {1e3 * result.path_rms:.2f} mm, max {1e3 * result.path_error.max():.2f} mm")
    ax2.legend(fontsize=8)
    fig.suptitle(command, fontsize=9)
    fig.tight_layout()
    png = os.path.join(out, "wipe_table.png")
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return [csv_path, png]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skill", default=SKILL)
    ap.add_argument("--out", default=os.path.join("runs", "wipe_table"))
    ap.add_argument("--wipe-time", type=float, default=None, help="length of the wipe mode [s] (default: the skill's)")
    ap.add_argument("--settle", type=float, default=0.5, help="seconds after contact that are not scored")
    args = ap.parse_args(argv)
    r = run_wipe(args.skill, wipe_time=args.wipe_time, settle=args.settle)
    files = save(r, args.out, "python -m lab.applications.wipe_study" + (f" --wipe-time {args.wipe_time}" if args.wipe_time else ""))
    print(f"wipe_table: {len(r.t)} ticks scored ({r.t[-1] - r.t[0]:.2f} s after a {args.settle} s settle)")
    print(f"normal force: command {r.target:g} N, true mean {r.force_true.mean():.3f} N, RMS error {r.force_rms_error:.3f} N "
          f"= {100 * r.force_rms_relative:.2f} % (target <= 10 %: {'MET' if r.force_rms_relative <= 0.1 else 'NOT MET'}); "
          f"measured (with noise) RMS error {np.sqrt(np.mean((r.force_meas - r.target) ** 2)):.3f} N")
    print(f"in-plane path error: RMS {1e3 * r.path_rms:.2f} mm, max {1e3 * r.path_error.max():.2f} mm")
    print("wrote " + ", ".join(files))
    return 0 if not r.fault else 1


if __name__ == "__main__":
    raise SystemExit(main())
