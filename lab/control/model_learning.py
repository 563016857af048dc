"""Model learning on the figure-eight (proposal 4.5.2, item 4): the RMS error falls to the exact model's.

The plant is a `ModelPerturbation` draw (joint friction and a payload in DART); the controller starts
from that draw's wrong model and learns the inverse dynamics online while it tracks
(`LearnedDynamics`: ridge regression on Pinocchio's joint-torque regressor plus viscous and
Coulomb friction, re-solved every ``update_every`` seconds and plugged into the Gauss
controller in place). Each cycle's RMS task error is compared with the same cycles run by
the draw's wrong model (no learning) and by its exact model (the plant as a model: payload
and friction known). Target (issue 12): within 2x of the exact model after 30 s of data.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from motorik.runtime.control.model_learning import LearnedDynamics
from .figure_eight import METRICS, Gains, track
from .model_error import ModelPerturbation

__all__ = ["LearningStudy", "cycle_rms", "run_learning_study", "TARGET_SECONDS", "TARGET_RATIO"]

TARGET_SECONDS = 30.0  # [s] of data after which ...
TARGET_RATIO = 2.0  # ... the learned model's RMS is within this factor of the exact model's


def cycle_rms(tr, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(t_end (K,), rms (K,))``: the RMS task error [m] of each full cycle after the warm-up."""
    err2 = np.sum((tr.x - tr.x_ref) ** 2, axis=1)
    t0 = tr.t[tr.measured][0]
    step = float(tr.t[1] - tr.t[0])
    n = int(np.floor((tr.t[-1] + step - t0) / period + 1e-9))  # the last sample is one step before a cycle's end
    ends, out = [], []
    for k in range(n):
        sel = (tr.t >= t0 + k * period - 1e-9) & (tr.t < t0 + (k + 1) * period - 1e-9)
        ends.append(t0 + (k + 1) * period)
        out.append(float(np.sqrt(np.mean(err2[sel]))))
    return np.array(ends), np.array(out)


@dataclass
class LearningStudy:
    """Per metric: cycle end times [s of data], and the per-cycle RMS [m] learned / wrong / exact."""

    period: float
    draw: int
    curves: dict = field(default_factory=dict)  # metric -> {"t", "learned", "wrong", "exact", "samples", "refused"}
    null_space: str = "passive"

    def at_target(self, metric: str) -> tuple[float, float, float]:
        """``(t, learned RMS, exact RMS)`` of the first cycle that ends with >= TARGET_SECONDS of data."""
        c = self.curves[metric]
        k = int(np.searchsorted(c["t"], TARGET_SECONDS - 1e-9))
        k = min(k, len(c["t"]) - 1)
        return float(c["t"][k]), float(c["learned"][k]), float(np.median(c["exact"]))

    def met(self, metric: str) -> bool:
        t, learned, exact = self.at_target(metric)
        return t >= TARGET_SECONDS - 1e-9 and learned <= TARGET_RATIO * exact

    def table(self) -> str:
        lines = [f"model learning on the figure-eight ({self.period:g} s per cycle; plant and wrong model of model-error "
                 f"draw {self.draw}; null-space law: {self.null_space})",
                 f"{'metric':<8}  {'wrong model':>12}  {'exact model':>12}  {'learned, 1st cycle':>18}  "
                 f"{'learned @' + format(TARGET_SECONDS, 'g') + ' s':>14}  {'ratio to exact':>14}  target (<= {TARGET_RATIO:g}x)"]
        for m, c in self.curves.items():
            t, learned, exact = self.at_target(m)
            lines.append(f"{'N=' + m:<8}  {np.median(c['wrong']):>12.3e}  {exact:>12.3e}  {c['learned'][0]:>18.3e}  "
                         f"{learned:>14.3e}  {learned / exact:>14.2f}  {'met' if self.met(m) else 'NOT met'}"
                         f" (cycle ending at {t:g} s of data)")
        return "\n".join(lines)

    def save(self, outdir: str, command: str) -> list[str]:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        os.makedirs(outdir, exist_ok=True)
        js = os.path.join(outdir, "model_learning.json")
        with open(js, "w") as fh:
            json.dump({"command": command, "period": self.period, "draw": self.draw, "null_space": self.null_space,
                       "curves": {m: {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in c.items()}
                                  for m, c in self.curves.items()}}, fh, indent=1)
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
        colors = {"M^-2": "tab:blue", "M^-1": "tab:orange", "I": "tab:green"}
        for m, c in self.curves.items():
            col = colors.get(m)
            ax.semilogy(c["t"], np.asarray(c["learned"]) * 1e3, "o-", color=col, ms=3, label=f"N={m} learned")
            ax.semilogy(c["t"], np.asarray(c["wrong"]) * 1e3, ":", color=col, label=f"N={m} wrong model")
            ax.semilogy(c["t"], np.asarray(c["exact"]) * 1e3, "--", color=col, label=f"N={m} exact model")
        ax.axvline(TARGET_SECONDS, color="grey", lw=0.8)
        ax.set_xlabel("data so far [s] (end of each cycle)")
        ax.set_ylabel("RMS task error of the cycle [mm]")
        ax.set_title(f"learning the inverse dynamics online, {self.period:g} s per cycle")
        ax.legend(fontsize=7, ncol=3)
        fig.suptitle(command, fontsize=9)
        fig.tight_layout()
        png = os.path.join(outdir, "model_learning.png")
        fig.savefig(png, dpi=110)
        plt.close(fig)
        return [js, png]


def run_learning_study(robot=None, *, draw: int = 1, metrics=METRICS, period: float = 4.0, cycles: int = 10,
                       warmup_cycles: float = 0.5, update_every: float = 0.5, dt: float = 1e-3, gains: Gains = Gains(),
                       null_space: str = "passive", spec: ModelPerturbation = ModelPerturbation(), progress: bool = True) -> LearningStudy:
    """Learn online under each metric; the wrong and exact models run the same cycles for reference.

    Parameters
    ----------
    draw : int
        Seed of the `ModelPerturbation` draw (plant friction and payload, the controller's prior).
    cycles, warmup_cycles : measured cycles after the amplitude ramp (the learner sees the ramp too).
    update_every : float
        [s] between two solves of the regression.
    """
    if robot is None:
        from motorik.robots import load_robot

        robot = load_robot("panda")
    from tqdm import tqdm

    model = robot.model
    d = spec.draw(model, draw)
    wrong, exact = d.controller(model), d.true_model(model)
    plant = d.plant(robot, dt)
    study = LearningStudy(period=float(period), draw=int(draw), null_space=null_space)
    every = max(1, int(round(update_every / dt)))
    bar = tqdm(total=3 * len(metrics), desc="model-learning runs", disable=not progress)
    for m in metrics:
        learner = LearnedDynamics(wrong)

        def observe(q, qd, u, qd_next, learner=learner):
            learner.add_transition(q, qd, u, qd_next, dt)
            if learner.samples % every == 0:
                learner.update()

        run = dict(cycles=cycles, warmup_cycles=warmup_cycles, dt=dt, gains=gains, plant=plant, null_space=null_space)
        tr_l = track(robot, m, period, controller=learner.model, observer=observe, model_label="learned", **run)
        bar.update()
        tr_w = track(robot, m, period, controller=wrong, model_label="wrong", **run)
        bar.update()
        tr_e = track(robot, m, period, controller=exact, model_label="exact", **run)
        bar.update()
        t_end, learned = cycle_rms(tr_l, period)
        _, rms_w = cycle_rms(tr_w, period)
        _, rms_e = cycle_rms(tr_e, period)
        study.curves[m] = {"t": t_end, "learned": learned, "wrong": rms_w, "exact": rms_e,
                           "samples": learner.samples, "refused": learner.refused,
                           "diverged": [tr.diverged_at for tr in (tr_l, tr_w, tr_e)]}
    bar.close()
    return study
