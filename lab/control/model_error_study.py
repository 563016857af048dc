"""Table 4.1 with model errors that tell the metrics apart: non-uniform per-link errors over draws.

For each of ``draws`` random `ModelPerturbation` draws (per-link mass, inertia and centre-of-mass
errors in the controller's model; unmodelled joint friction and a payload in the hand in the
DART plant) the figure-eight runs under each metric at each speed; the table gives the RMS
task error per metric and speed as the median [p10–p90] over the draws, beside the proposal's
Table 4.1 (real Sarcos arm) and the exact-model floor (exact model, ideal plant), how often each
metric was the best of a draw, and its per-draw ratio to ``N = M⁻²``. The verdict line says
plainly whether ``M⁻²`` comes out best.

Measured (``python -m lab.control --draws 10 --cycles 1 --model-error 1``, passive null-space
law, seeds 0-9, 8 s and 4 s per cycle, 1 warm-up cycle; 2-core machine under a load of ~2):
RMS median [p10–p90] slow / fast: ``M⁻²`` 4.7 [4.0–5.7] / 4.7 [3.9–5.7] mm, ``M⁻¹`` 4.9
[4.1–5.7] / 4.9 [4.1–5.8] mm, ``I`` 5.2 [4.2–6.0] / 5.1 [4.2–6.1] mm; ``M⁻²`` best in 10/10
draws at both speeds; per-draw ratios ``M⁻¹/M⁻²`` 1.041 [1.026–1.043] / 1.047 [1.027–1.059],
``I/M⁻²`` 1.077 [1.047–1.128] / 1.085 [1.065–1.149]; no run diverged, largest
``|q̇_j|/q̇_max_j`` 0.86. The ordering is the proposal's (12.2 < 12.6 < 13.0 mm slow) with gaps of the
same size (here 4-9 %, there 3-8 %); the errors are ~2.6x smaller than on the real Sarcos arm.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from .figure_eight import METRICS, PAPER_RMS, PERIODS, Gains, track
from .model_error import ModelPerturbation

__all__ = ["ModelErrorStudy", "run_model_error_study"]

SPEED = {8.0: "slow", 4.0: "fast"}


@dataclass
class ModelErrorStudy:
    """Runs keyed by (draw seed, period, metric): dicts with rms, speed_limit_ratio, diverged_at, clamped."""

    runs: dict = field(default_factory=dict)
    exact: dict = field(default_factory=dict)  # (period, metric) -> RMS with the exact model on the ideal plant
    seeds: tuple = ()
    periods: tuple = ()
    metrics: tuple = ()
    null_space: str = "passive"
    spec: ModelPerturbation = ModelPerturbation()

    def rms(self, period: float, metric: str) -> np.ndarray:
        """(draws,) RMS [m] of ``metric`` at ``period`` (NaN for a run that diverged)."""
        return np.array([np.nan if self.runs[(s, period, metric)]["diverged_at"] is not None
                         else self.runs[(s, period, metric)]["rms"] for s in self.seeds])

    def best_counts(self, period: float) -> dict:
        """How many draws each metric had the lowest RMS in."""
        R = np.array([self.rms(period, m) for m in self.metrics])  # (metrics, draws)
        best = np.nanargmin(np.where(np.isnan(R), np.inf, R), axis=0)
        return {m: int(np.sum(best == i)) for i, m in enumerate(self.metrics)}

    def m2_best(self) -> bool:
        """``N = M⁻²`` has the lowest median RMS at every speed and is the best of most draws."""
        if "M^-2" not in self.metrics:
            return False
        for p in self.periods:
            med = {m: float(np.nanmedian(self.rms(p, m))) for m in self.metrics}
            if min(med, key=med.get) != "M^-2" or self.best_counts(p)["M^-2"] * 2 <= len(self.seeds):
                return False
        return True

    def table(self) -> str:
        def spread(x):
            x = x[np.isfinite(x)]
            if x.size == 0:
                return "diverged"
            return f"{np.median(x):.4f} [{np.percentile(x, 10):.4f}-{np.percentile(x, 90):.4f}]"

        s = self.spec
        lines = [f"Table 4.1 with non-uniform model errors: {len(self.seeds)} draws (link masses ±{s.mass:.0%}, principal "
                 f"inertias ±{s.inertia:.0%}, centres of mass ±{s.com * 100:g} cm in the controller's model; joint friction "
                 f"{s.viscous[0]:g}-{s.viscous[1]:g} N m s/rad + {s.coulomb[0]:g}-{s.coulomb[1]:g} N m and a "
                 f"{s.payload[0]:g}-{s.payload[1]:g} kg payload in the plant); null-space law: {self.null_space}",
                 "RMS task error [m], median [p10-p90] over the draws; paper = real Sarcos arm; exact = exact model, "
                 "ideal plant"]
        head = f"{'metric':<8}" + "".join(f"  {SPEED.get(p, f'{p:g}s') + ' RMS [m]':>28}" for p in self.periods)
        head += "".join(f"  {'best ' + SPEED.get(p, f'{p:g}s'):>10}" for p in self.periods)
        show_paper = set(self.periods) <= set(PERIODS)
        if show_paper:
            head += "".join(f"  {'paper ' + SPEED[p]:>10}" for p in self.periods)
        if self.exact:
            head += "".join(f"  {'exact ' + SPEED.get(p, f'{p:g}s'):>11}" for p in self.periods)
        lines.append(head)
        for m in self.metrics:
            row = f"{'N=' + m:<8}" + "".join(f"  {spread(self.rms(p, m)):>28}" for p in self.periods)
            row += "".join(f"  {str(self.best_counts(p)[m]) + '/' + str(len(self.seeds)):>10}" for p in self.periods)
            if show_paper:
                row += "".join(f"  {PAPER_RMS[m][PERIODS.index(p)]:>10.4f}" for p in self.periods)
            if self.exact:
                row += "".join(f"  {self.exact.get((p, m), float('nan')):>11.2e}" for p in self.periods)
            lines.append(row)
        if "M^-2" in self.metrics:
            for m in self.metrics:
                if m == "M^-2":
                    continue
                parts = []
                for p in self.periods:
                    r = self.rms(p, m) / self.rms(p, "M^-2")
                    r = r[np.isfinite(r)]
                    parts.append(f"{SPEED.get(p, p)} {np.median(r):.3f} [{np.percentile(r, 10):.3f}-{np.percentile(r, 90):.3f}]"
                                 if r.size else f"{SPEED.get(p, p)} -")
                lines.append(f"per-draw ratio N={m} / N=M^-2: " + ", ".join(parts))
        ratio = max(r["speed_limit_ratio"] for r in self.runs.values())
        div = sum(r["diverged_at"] is not None for r in self.runs.values())
        lines.append(f"largest |qd_j| / qd_max_j over all runs: {ratio:.3g}; runs that diverged: {div} of {len(self.runs)}")
        if "M^-2" in self.metrics:
            verdict = ("M^-2 comes out best: the lowest median RMS at every speed and the best metric in most draws"
                       if self.m2_best() else "M^-2 does NOT come out best (see the medians and counts above)")
            lines.append(verdict)
        return "\n".join(lines)

    def save(self, outdir: str, command: str) -> list[str]:
        """``model_errors.json`` (every run) and ``model_errors.png`` (RMS per metric per draw) under ``outdir``."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        os.makedirs(outdir, exist_ok=True)
        js = os.path.join(outdir, "model_errors.json")
        with open(js, "w") as fh:
            json.dump({"command": command, "null_space": self.null_space, "spec": self.spec.__dict__,
                       "exact": {f"{p}:{m}": v for (p, m), v in self.exact.items()},
                       "runs": [dict(seed=k[0], period=k[1], metric=k[2], **v) for k, v in self.runs.items()]},
                      fh, indent=1, default=float)
        fig, axes = plt.subplots(1, len(self.periods), figsize=(5.5 * len(self.periods), 4), squeeze=False)
        colors = {"M^-2": "tab:blue", "M^-1": "tab:orange", "I": "tab:green"}
        for c, p in enumerate(self.periods):
            ax = axes[0][c]
            for i, m in enumerate(self.metrics):
                r = self.rms(p, m)
                ax.scatter(np.full(r.size, i) + np.linspace(-0.15, 0.15, r.size), r * 1e3, color=colors.get(m), s=14)
                ax.hlines(np.nanmedian(r) * 1e3, i - 0.3, i + 0.3, color="k")
                if set(self.periods) <= set(PERIODS):
                    ax.plot(i, PAPER_RMS[m][PERIODS.index(p)] * 1e3, "kx")
            for s in self.seeds:  # one line per draw: the ordering within a draw
                ax.plot(range(len(self.metrics)), [self.runs[(s, p, m)]["rms"] * 1e3 for m in self.metrics],
                        color="grey", lw=0.4, alpha=0.5)
            ax.set_xticks(range(len(self.metrics)), [f"N={m}" for m in self.metrics])
            ax.set_ylabel("RMS task error [mm]")
            ax.set_title(f"{p:g} s per cycle ({SPEED.get(p, '')}); bar = median, x = paper")
        fig.suptitle(f"{command}\nfigure-eight under non-uniform model errors, {len(self.seeds)} draws", fontsize=10)
        fig.tight_layout()
        png = os.path.join(outdir, "model_errors.png")
        fig.savefig(png, dpi=110)
        plt.close(fig)
        return [js, png]


def run_model_error_study(robot=None, *, draws: int = 10, first_seed: int = 0, periods=PERIODS, metrics=METRICS,
                          spec: ModelPerturbation = ModelPerturbation(), cycles: int = 2, warmup_cycles: float = 1.0,
                          dt: float = 1e-3, gains: Gains = Gains(), null_space: str = "passive", exact: bool = True,
                          progress: bool = True) -> ModelErrorStudy:
    """Every (draw, period, metric); see `figure_eight.track` for the run parameters.

    ``exact``: also run the exact model on the ideal plant once per (period, metric) (the floor).
    """
    if robot is None:
        from motorik.robots import load_robot

        robot = load_robot("panda")
    from tqdm import tqdm

    seeds = tuple(range(first_seed, first_seed + draws))
    study = ModelErrorStudy(seeds=seeds, periods=tuple(periods), metrics=tuple(metrics), null_space=null_space, spec=spec)
    model = robot.model
    combos = [(s, p, m) for s in seeds for p in periods for m in metrics]
    bar = tqdm(total=len(combos) + (len(periods) * len(metrics) if exact else 0), desc="model-error runs",
               disable=not progress)
    if exact:
        plant = robot.simulation(dt=dt)
        for p in periods:
            for m in metrics:
                study.exact[(p, m)] = track(robot, m, p, cycles=cycles, warmup_cycles=warmup_cycles, dt=dt, gains=gains,
                                            plant=plant, null_space=null_space).rms
                bar.update()
    for s in seeds:
        draw = spec.draw(model, s)
        ctrl = draw.controller(model)
        plant = draw.plant(robot, dt)
        for p in periods:
            for m in metrics:
                tr = track(robot, m, p, cycles=cycles, warmup_cycles=warmup_cycles, dt=dt, gains=gains, plant=plant,
                           controller=ctrl, model_label=draw.label, null_space=null_space)
                study.runs[(s, p, m)] = {"rms": tr.rms, "speed_limit_ratio": tr.speed_limit_ratio,
                                         "diverged_at": tr.diverged_at, "clamped": tr.clamped_steps,
                                         "max_joint_speed": tr.max_joint_speed}
                bar.update()
    bar.close()
    return study
