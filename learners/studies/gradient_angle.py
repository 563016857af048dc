"""Fig. 3.5: angle between estimated and true gradient vs. number of sampled episodes.

Problems (one random instance and policy per seed): random 3-state/3-action MDPs with
Gibbs policies, and random stable 4-D LQG problems with linear Gaussian policies; both
discounted (gamma = 0.9) infinite-horizon objectives, simulated for 80 steps (gamma^80 ~
2e-4) with the true gradients in closed form (learners.systems).

Methods: ``gpomdp`` (optimal time-variant baseline) against the vanilla gradient;
``enac`` (3.93), ``nac-lstdq`` (LSTD-Q(0) with the exact value basis: one-hot states,
quadratic features for LQG), ``projection`` (Q -> A, constant baseline) and
``fisher-gpomdp`` (separate estimates of F and grad J, Kakade 2002) against the natural
gradient F^-1 grad J. Angles of natural gradients on the MDP are taken after removing the
Fisher null space (per-state constant logit shifts).
"""

from __future__ import annotations

import numpy as np

from .. import estimators as est
from ..systems import LinearQuadratic, RandomMDP
from .common import command_line, run_jobs, write_rows

GAMMA = 0.9
HORIZON = 80
SAMPLES = (5, 10, 20, 50, 100, 200, 500, 1000)
METHODS = ("gpomdp", "fisher-gpomdp", "projection", "enac", "nac-lstdq")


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


def one(kind, seed, samples):
    p, pol, th, feats, proj = _problem(kind, seed)
    Mmax = max(samples)
    X, U, r, _ = p.simulate(pol, np.tile(th, (Mmax, 1)), np.random.default_rng([seed, 7]))
    g_all = pol.grad_log(th, X[:, :-1], U)
    grad, nat = p.gradient(th), proj(p.natural_gradient(th))
    disc = GAMMA ** np.arange(HORIZON)
    rows = []
    for M in samples:
        g, rr, XX = g_all[:M], r[:M], X[:M]
        S, R = est.episodic_terms(g, rr, GAMMA)
        vg = est.gpomdp(g, rr, "optimal", GAMMA)
        Fh = np.einsum("t,mtp,mtq->pq", disc, g, g) / M
        out = {
            "gpomdp": (vg, grad),
            "fisher-gpomdp": (proj(np.linalg.lstsq(Fh, vg, rcond=None)[0]), nat),
            "projection": (proj(est.projection(g, rr, gamma=GAMMA, n_steps=HORIZON // 2)), nat),
            "enac": (proj(est.enac(S, R)[0]), nat),
            "nac-lstdq": (proj(est.lstdq(g, feats(XX), rr, gamma=GAMMA)), nat),
        }
        for m in METHODS:
            rows.append((m, kind, seed, M, _angle(*out[m])))
    return rows


def run(seeds=10, out="runs/studies", workers=2, quick=False):
    samples = SAMPLES[:4] if quick else SAMPLES
    jobs = [(k, s, samples) for k in ("mdp", "lqg") for s in range(seeds)]
    rows = [r for res in run_jobs(one, jobs, workers) for r in res]
    from pathlib import Path

    outp = Path(out)
    write_rows(outp / "gradient-angle.csv", rows, ("method", "problem", "seed", "samples", "angle_deg"))
    _plot(rows, outp / "gradient-angle.png", command_line("gradient-angle", seeds, out), samples)
    lines = ["# gradient-angle: median angle [deg] to the true gradient (vanilla for gpomdp, natural otherwise)",
             f"{'problem':<6} {'method':<14} " + " ".join(f"{m:>7}" for m in samples)]
    for k in ("mdp", "lqg"):
        for m in METHODS:
            med = [np.median([r[4] for r in rows if r[0] == m and r[1] == k and r[3] == M]) for M in samples]
            lines.append(f"{k:<6} {m:<14} " + " ".join(f"{v:7.1f}" for v in med))
    text = "\n".join(lines)
    (outp / "gradient-angle_summary.txt").write_text(text + "\n")
    return text


def _plot(rows, path, title, samples):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for ax, k in zip(axes, ("mdp", "lqg")):
        for m in METHODS:
            a = np.array([[r[4] for r in rows if r[0] == m and r[1] == k and r[3] == M] for M in samples])
            ax.semilogx(samples, np.median(a, 1), "o-", label=m)
            ax.fill_between(samples, np.percentile(a, 25, 1), np.percentile(a, 75, 1), alpha=0.15)
        ax.set_xlabel("episodes")
        ax.set_ylabel("angle to true gradient [deg]")
        ax.set_title({"mdp": "3-state/3-action MDPs, Gibbs policies", "lqg": "4-D LQG"}[k], fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
