"""Fig. 3.5: angle between estimated and true gradient vs. number of sampled episodes.

Setup (proposal Sec. 3.3.2.1): per seed one random problem and policy -- 3-state/3-action
MDPs with Gibbs policies, and stable 4-D LQG problems with linear Gaussian policies
(spectral radius of A below 0.95; a random gain that keeps A + b k^T stable; sigma = 0.5);
both discounted (gamma = 0.9) infinite-horizon objectives with the true gradients in
closed form (learners.systems). The angle is the one the proposal uses: to the vanilla
gradient for ``gpomdp``, to the natural gradient F^-1 grad J for the natural estimators.

Methods: ``gpomdp`` (optimal time-variant baseline, 3.28); ``fisher-gpomdp`` (separate
estimates of F and grad J, Kakade 2002); ``projection`` (Q -> A with a constant baseline,
3.89-3.90, regressed on the first 40 steps); ``enac`` (3.93, the constant basis only);
``enac-x0`` (3.92: the start-state term psi(x_0)^T v with psi the exact value basis of the
start state -- one-hot states for the MDP, quadratic features for the LQG); ``nac-lstdq``
(LSTD-Q(0) with the exact value basis). Every estimator sees the same episodes (nested:
the first M of one sample of the largest M).

Deviations, and why: (1) episodes are simulated for 80 steps (gamma^80 ~ 2e-4) -- the
proposal does not say how its infinite-horizon episodes end; (2) (3.92)-(3.93) print
``gamma^n`` inside the sum over t; we use ``gamma^t`` (Peters & Schaal 2008); (3) the
Fisher null space of the Gibbs policy (per-state logit shifts) is projected out of the
natural gradients before taking angles -- otherwise the angle is not defined.

Output: ``gradient-angle.csv`` (method, problem, seed, samples, angle_deg), the PNG, and
per seed the episodes needed to reach 5 degrees (first M of the grid).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motorik.learners import estimators as est
from motorik.learners.systems import LinearQuadratic, RandomMDP
from .claims import LEVEL, Claim
from .common import command_line, read_rows, run_jobs, write_meta, write_rows
from .stats import bootstrap_ci, fmt_spread, wilcoxon_greater

NAME = "gradient-angle"
FIGURE = "Fig. 3.5"
TITLE = "Gradient estimates: angle to the true gradient vs. episodes"
GAMMA = 0.9
HORIZON = 80
LEVEL_DEG = 5.0
METHODS = ("gpomdp", "fisher-gpomdp", "projection", "enac", "enac-x0", "nac-lstdq")
COLUMNS = ("method", "problem", "seed", "samples", "angle_deg")


def sample_grid(quick: bool) -> np.ndarray:
    hi, n = (1500, 24) if quick else (5000, 40)
    return np.unique(np.round(np.logspace(np.log10(5), np.log10(hi), n)).astype(int))


def _angle(a, b):
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300)
    return float(np.degrees(np.arccos(np.clip(c, -1, 1))))


def _problem(kind, seed):
    rng = np.random.default_rng([seed, 0 if kind == "mdp" else 1])
    if kind == "mdp":
        p = RandomMDP.random(rng, gamma=GAMMA, sim_horizon=HORIZON)
        th = rng.standard_normal(9)
        return p, p.policy, th, p.onehot_features, p.project
    while True:
        p = LinearQuadratic.random(4, rng, gamma=GAMMA, horizon=None, sim_horizon=HORIZON)
        k = 0.2 * rng.standard_normal(4)
        if max(abs(np.linalg.eigvals(p.A + np.outer(p.b, k)))) < 0.95:
            break
    th = np.r_[k, np.log(0.5)]
    return p, p.policy, th, LinearQuadratic.quadratic_features, (lambda v: v)


def one(kind, seed, samples, methods=METHODS):
    p, pol, th, feats, proj = _problem(kind, seed)
    Mmax = max(samples)
    X, U, r, _ = p.simulate(pol, np.tile(th, (Mmax, 1)), np.random.default_rng([seed, 7]))
    g_all = pol.grad_log(th, X[:, :-1], U)
    grad, nat = p.gradient(th), proj(p.natural_gradient(th))
    disc = GAMMA ** np.arange(HORIZON)  # noqa: F841 (used by fisher_gpomdp)
    psi0_all = feats(X[:, 0])
    rows = []
    for M in samples:
        g, rr, XX = g_all[:M], r[:M], X[:M]
        S, R = est.episodic_terms(g, rr, GAMMA)
        vg = est.gpomdp(g, rr, "optimal", GAMMA) if ("gpomdp" in methods or "fisher-gpomdp" in methods) else None

        def fisher_gpomdp():
            Fh = np.einsum("t,mtp,mtq->pq", disc, g, g) / M
            return proj(np.linalg.lstsq(Fh, vg, rcond=None)[0]), nat

        est_of = {
            "gpomdp": lambda: (vg, grad),
            "fisher-gpomdp": fisher_gpomdp,
            "projection": lambda: (proj(est.projection(g, rr, gamma=GAMMA, n_steps=HORIZON // 2)), nat),
            "enac": lambda: (proj(est.enac(S, R)[0]), nat),
            "enac-x0": lambda: (proj(est.enac(S, R, psi0=psi0_all[:M])[0]), nat),
            "nac-lstdq": lambda: (proj(est.lstdq(g, feats(XX), rr, gamma=GAMMA)), nat),
        }
        out = {m: est_of[m]() for m in methods}
        for m in methods:
            rows.append((m, kind, seed, int(M), _angle(*out[m])))
    return rows


def run(seeds=30, out="runs/studies", workers=2, quick=False):
    samples = sample_grid(quick)
    jobs = [(k, s, samples) for k in ("lqg", "mdp") for s in range(seeds)]
    rows = [r for res in run_jobs(one, jobs, workers) for r in res]
    outp = Path(out)
    write_rows(outp / f"{NAME}.csv", rows, COLUMNS)
    write_meta(outp, NAME, seeds=seeds, quick=quick, samples=samples.tolist(), gamma=GAMMA, horizon=HORIZON)
    _plot(rows, outp / f"{NAME}.png", command_line(NAME, seeds, out), samples)
    text = summary(out)
    (outp / f"{NAME}_summary.txt").write_text(text + "\n")
    return text


def episodes_to_level(rows, kind, method, level=LEVEL_DEG):
    """Per seed (sorted): the first sample size with angle <= level; inf if never."""
    by_seed = {}
    for r in rows:
        if r["method"] == method and r["problem"] == kind:
            by_seed.setdefault(int(r["seed"]), []).append((int(r["samples"]), float(r["angle_deg"])))
    res = []
    for s in sorted(by_seed):
        hit = [M for M, a in sorted(by_seed[s]) if a <= level]
        res.append(hit[0] if hit else np.inf)
    return np.array(res, float)


def summary(out) -> str:
    rows = read_rows(Path(out) / f"{NAME}.csv")
    grid = sorted({int(r["samples"]) for r in rows})
    show = [M for M in (10, 50, 100, 500, 1000) if M in grid] or grid[:: max(1, len(grid) // 5)]
    lines = [f"# {NAME}: median angle [deg] to the true gradient (vanilla for gpomdp, natural otherwise)",
             f"{'problem':<6} {'method':<14} " + " ".join(f"{m:>7}" for m in show) + "   episodes to 5 deg: median [p25, p75]"]
    for k in ("lqg", "mdp"):
        for m in METHODS:
            med = [np.median([float(r["angle_deg"]) for r in rows if r["method"] == m and r["problem"] == k
                              and int(r["samples"]) == M]) for M in show]
            e = episodes_to_level(rows, k, m)
            lines.append(f"{k:<6} {m:<14} " + " ".join(f"{v:7.1f}" for v in med) + "   " + fmt_spread(e, "{:.0f}"))
    return "\n".join(lines)


def _ratio_claims(rows, kind, fast, slow, figure, proposal, factors=(1.0,), claimed=1.0, target=None):
    """Claims on the per-seed ratio N_slow / N_fast of episodes to 5 degrees, one per factor f:
    "ratio > f" if the data show it, else "ratio < f" if they show that, else inconclusive.
    The verdict is about the proposal's claim "ratio > ``claimed``"."""
    a, b = episodes_to_level(rows, kind, fast), episodes_to_level(rows, kind, slow)
    cap = 2 * max(int(r["samples"]) for r in rows)  # 'never' counts as twice the largest sample
    a, b = np.where(np.isfinite(a), a, cap), np.where(np.isfinite(b), b, cap)
    lr = np.log(b) - np.log(a)
    med, lo, hi = bootstrap_ci(np.exp(lr))
    measured = (f"episodes to {LEVEL_DEG:g} deg: {fast} {fmt_spread(a, '{:.0f}')}, {slow} {fmt_spread(b, '{:.0f}')}; "
                f"per-seed ratio {slow}/{fast} median {med:.2g} (95 % CI {lo:.2g}-{hi:.2g})")
    out = []
    for f in factors:
        p_more, p_less = wilcoxon_greater(lr - np.log(f)), wilcoxon_greater(np.log(f) - lr)
        what = "fewer episodes than" if f == 1.0 else f"at least {f:g}x fewer episodes than"
        if f == target:  # the target
            holds = p_more < LEVEL
            stmt = f"{fast} needs {what} {slow} to reach {LEVEL_DEG:g} deg" if holds else \
                f"{fast} is not shown to need {what} {slow}"
            out.append(Claim(figure, f"target: {fast} at least {f:g}x fewer episodes than {slow} to {LEVEL_DEG:g} deg",
                             stmt, measured, f"one-sided Wilcoxon signed-rank on the per-seed log ratios (ratio > {f:g}), "
                             f"p = {p_more:.2g} (level {LEVEL})", holds, "target met" if holds else "target not met"))
            continue
        if p_more < LEVEL:
            stmt, p, holds = f"{fast} needs {what} {slow} to reach {LEVEL_DEG:g} deg", p_more, True
            verdict = "reproduced" if f >= claimed else "partly"
        elif p_less < LEVEL:
            stmt, p, holds = (f"{fast} does not need {what} {slow} (ratio < {f:g})" if f > 1.0 else
                              f"{fast} needs MORE episodes than {slow} to reach {LEVEL_DEG:g} deg"), p_less, True
            verdict = "refuted"
        else:
            stmt, p, holds = f"{fast} vs {slow}: ratio {f:g} neither exceeded nor undercut", max(p_more, p_less), False
            verdict = "not reproduced"
        out.append(Claim(figure, proposal, stmt, measured,
                         f"one-sided Wilcoxon signed-rank on the per-seed log ratios, p = {p:.2g} (level {LEVEL})",
                         holds, verdict))
    return out


def claims(out):
    rows = read_rows(Path(out) / f"{NAME}.csv")
    prop = ("the convergence of Natural Actor-Critic with LSTD-Q(0) and episodic Natural Actor-Critic to the true "
            "natural policy gradients is at least several order of magnitude faster [than GPOMDP]")
    cl = []
    for kind, fig in (("lqg", "Fig. 3.5 (LQG)"), ("mdp", "Fig. 3.5 (MDP)")):
        cl += _ratio_claims(rows, kind, "enac-x0", "gpomdp", fig, prop, factors=(1.0, 5.0, 100.0), claimed=100.0,
                            target=5.0 if kind == "lqg" else None)
        cl += _ratio_claims(rows, kind, "nac-lstdq", "enac-x0", fig,
                            "LSTD-Q(lambda) clearly outperforms Episodic Natural Actor-Critic")
        cl += _ratio_claims(rows, kind, "enac-x0", "projection", fig,
                            "this method easily out performs the projection Q -> A", claimed=1.0)
        cl += _ratio_claims(rows, kind, "enac-x0", "fisher-gpomdp", fig,
                            "[it out performs] the separate estimation of Fisher information matrix and gradient")
    cl += _ratio_claims(rows, "lqg", "enac-x0", "enac", "Fig. 3.5 (LQG)",
                        "(3.92): the start-state term psi(x_0)^T v belongs in the episodic regression")
    return cl


def _plot(rows, path, title, samples):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, k in zip(axes, ("mdp", "lqg")):
        for m in METHODS:
            a = np.array([[r[4] for r in rows if r[0] == m and r[1] == k and r[3] == M] for M in samples])
            ax.loglog(samples, np.median(a, 1), "-", label=m)
            ax.fill_between(samples, np.percentile(a, 25, 1), np.percentile(a, 75, 1), alpha=0.15)
        ax.axhline(LEVEL_DEG, color="k", lw=0.5, ls=":")
        ax.set_xlabel("episodes")
        ax.set_ylabel("angle to true gradient [deg] (median, IQR)")
        ax.set_title({"mdp": "3-state/3-action MDPs, Gibbs policies", "lqg": "4-D LQG"}[k], fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
