"""Fig. 3.10: single-step probability matching.

Setup (proposal Sec. 3.4.1): policy ``pi(u) = N(u | theta, 1)``, reward
``r(u) = c exp(-0.5 (u - 2)^2)`` (c = 1), theta_0 = -2. Each iteration samples n = 100
actions and sets theta to the reward-weighted mean (the EM step of Sec. 3.4.2). Exact EM
maps theta -> (theta + 2) / 2, so the distance to the optimum halves per iteration: after 9
iterations it is 4 / 2^9 ~ 0.008. Recorded: the exact J(theta) = exp(-(theta - 2)^2 / 4) /
sqrt(2); the best achievable is J(2) = 1/sqrt(2). Also compared in the same single-step
setting: eNAC and REINFORCE (same samples per iteration, step ``fisher`` with the learning
rate tuned on seeds 1000-1002 over the 7-point grid 0.125..8).

Deviation: the proposal does not say how many samples an iteration draws; 100.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motorik.learners.em import RewardWeightedEM
from motorik.learners.episodic import EpisodicPolicyGradient
from .claims import LEVEL, Claim
from .common import command_line, curves, plot_methods, read_meta, read_rows, write_meta, write_rows
from .stats import fmt_spread, mann_whitney
from .tuning import TUNING_COLUMNS, TUNING_SEEDS, grid_around, pick_best

NAME = "probability-matching"
FIGURE = "Fig. 3.10"
TITLE = "Single-step probability matching"
N_ITER = 20
N_SAMPLES = 100
METHODS = ("probability-matching", "enac", "reinforce")


def J(m):
    return float(np.exp(-((m - 2.0) ** 2) / 4) / np.sqrt(2))


def _run(method, seed, lr, n=N_SAMPLES):
    if method == "probability-matching":
        algo = RewardWeightedEM([-2.0], 1.0, n_samples=n, seed=seed)
    else:
        algo = EpisodicPolicyGradient([-2.0], 1.0, estimator=method, baseline="optimal", n_samples=n,
                                      learning_rate=lr, step="fisher", seed=seed)
    rows = [(method, seed, 0, J(algo.theta[0]))]
    for i in range(N_ITER):
        u = algo.ask()
        algo.tell(np.exp(-0.5 * (u[:, 0] - 2.0) ** 2))
        rows.append((method, seed, (i + 1) * n, J(algo.theta[0])))
    return rows


def run(seeds=20, out="runs/studies", workers=2, quick=False):
    grids = {m: grid_around(1.0) for m in ("enac", "reinforce")}
    tuning = [(m, lr, s, float(np.mean([r[3] for r in _run(m, s, lr)]))) for m in grids for lr in grids[m]
              for s in TUNING_SEEDS]
    best = pick_best(tuning, grids)
    rows = [r for m in METHODS for s in range(seeds) for r in _run(m, s, best.get(m, 1.0))]
    outp = Path(out)
    write_rows(outp / f"{NAME}.csv", rows)
    write_rows(outp / f"{NAME}_tuning.csv", tuning, TUNING_COLUMNS)
    write_meta(out, NAME, seeds=seeds, n_samples=N_SAMPLES, iterations=N_ITER, learning_rates=best)
    plot_methods(outp / f"{NAME}.png", read_rows(outp / f"{NAME}.csv"), command_line(NAME, seeds, out),
                 ylabel="J(theta) (exact)", ref=1 / np.sqrt(2), ref_label="J* = 1/sqrt(2)")
    text = summary(out)
    (outp / f"{NAME}_summary.txt").write_text(text + "\n")
    return text


def _distance_after(rows, method, it):
    """|theta - 2| per seed after ``it`` iterations, from the exact J (theta approaches 2 from below)."""
    e, y, _ = curves(rows)[method]
    j = y[:, it]
    return 2.0 * np.sqrt(np.maximum(-np.log(np.sqrt(2) * j), 0.0))


def summary(out):
    rows = read_rows(Path(out) / f"{NAME}.csv")
    meta = read_meta(out, NAME)
    lines = [f"# {NAME}: |theta - 2| after 9 iterations and J after 20 (J* = {1 / np.sqrt(2):.6f}); "
             f"{meta.get('n_samples')} samples per iteration; learning rates {meta.get('learning_rates')}"]
    for m in METHODS:
        lines.append(f"{m:<22} |theta_9 - 2| {fmt_spread(_distance_after(rows, m, 9))}   J_20 "
                     f"{fmt_spread(curves(rows)[m][1][:, -1], '{:.6f}')}")
    lines.append(f"# exact EM after 9 iterations: {4 / 2**9:.4f}")
    return "\n".join(lines)


def claims(out):
    rows = read_rows(Path(out) / f"{NAME}.csv")
    d9 = _distance_after(rows, "probability-matching", 9)
    prop = ("After just nine iterations, the policy matches the optimal policy in this parameterized policy class "
            "perfectly")
    # 100 samples per iteration leave a sampling error of ~0.05 in theta: "matches" = within 0.15
    ok = bool(np.all(d9 < 0.15))
    cl = [Claim(FIGURE, prop, "probability matching is within 0.15 of the optimum (from 4 away) after 9 iterations "
                "on every seed", f"|theta_9 - 2| {fmt_spread(d9)} (exact EM: {4 / 2**9:.4f})", "every reporting seed",
                ok, "reproduced" if ok else "refuted")]
    for m in ("enac", "reinforce"):
        dm = _distance_after(rows, m, 9)
        p = mann_whitney(d9, dm, "less")
        cl.append(Claim(FIGURE, "probability matching needs no learning rate and converges fast",
                        f"probability matching is closer to the optimum after 9 iterations than {m} (tuned)"
                        if p < LEVEL else f"probability matching is not closer after 9 iterations than {m} (tuned)",
                        f"|theta_9 - 2|: probability matching {fmt_spread(d9)}, {m} {fmt_spread(dm)}",
                        f"one-sided Mann-Whitney U, p = {p:.2g}", p < LEVEL, "reproduced" if p < LEVEL else "partly"))
    return cl
