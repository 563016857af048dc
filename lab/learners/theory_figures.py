"""Figs. 3.1-3.4: the proposal's illustrations, recomputed in closed form.

* Fig. 3.1 -- baselines on a toy problem with two states and two actions: one step, the
  state uniform, pi(u = 1 | x) = sigmoid(theta_x), reward 10 + [u == x] (a large common
  offset, as any unnormalised reward has). Per-episode terms S r of the likelihood-ratio
  gradient, with no baseline and with the optimal one (Thm 5), against the true gradient.
* Fig. 3.2 -- the optimal gain of a discounted LQR depends on the discount (which is what
  an eligibility rate lambda < 1 turns the objective into, Sec. 3.2.2.2): (a) 1-D,
  A = b = Q = R = 1; (b) 2-D, A = diag(1, 2), b = [2, 1], Q = I, R = 1; k*(gamma) from the
  discounted Riccati equation.
* Fig. 3.3 -- Q^pi(x, u) and A^pi(x, u) of the 1-D LQR (A = b = Q = R = 1, gamma = 0.95) for
  the gain k = -0.3 and sigma = 0.5: a bowl and a saddle.
* Fig. 3.4 -- vanilla vs natural gradient fields: (a, b) the same LQR in (k, sigma) (its
  "optimum" sigma -> 0 is on the boundary: sigma is kept >= 0.05, and the LQR flows are
  counted both to a return level and to a gain within 5 % of k*); (c, d)
  Kakade's two-state problem (stay/switch in each state, staying pays 1 in state 1 and 2 in
  state 2, switching 0, gamma = 0.95, start in state 1 with probability 0.9; the policy's
  one parameter per state is the logit of staying, a decision border on each state's
  choice). Both flows are followed with steps of the same length to count how many steps
  each needs to reach 95 % of the way to the best return.

Deviations: the proposal gives neither the toy problem of Fig. 3.1 nor the two-state
problem's rewards; we use the standard ones named above. Fig. 3.2 plots against the
discount gamma, as the caption does (the text calls it the eligibility rate).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from motorik.learners.systems import LinearQuadratic, RandomMDP
from .claims import Claim
from .common import command_line

NAME = "theory-figures"
FIGURE = "Figs. 3.1-3.4"
TITLE = "The proposal's illustrations in closed form"


def _sigmoid(z):
    return 1 / (1 + np.exp(-z))


# ------------------------------------------------------------------ Fig. 3.1

def fig31(theta=(0.0, 0.0)):
    """Per-episode gradient terms of the two-state toy with no / the optimal baseline.

    Returns {"true": grad (2,), "none": terms (4, 2), "optimal": terms (4, 2), "prob": (4,)}
    over the four (state, action) outcomes with their probabilities (exact, not sampled).
    """
    th = np.asarray(theta, float)
    outcomes, probs, S, R = [], [], [], []
    for x in (0, 1):
        p1 = _sigmoid(th[x])
        for u in (0, 1):
            s = np.zeros(2)
            s[x] = u - p1
            outcomes.append((x, u))
            probs.append(0.5 * (p1 if u else 1 - p1))
            S.append(s)
            R.append(10.0 + float(u == x))
    S, R, probs = np.array(S), np.array(R), np.array(probs)
    true = probs @ (S * R[:, None])
    s2 = np.sum(S**2, 1)
    b = (probs * s2) @ R / (probs @ s2)  # Thm 5 (3.40), in expectation
    return {"true": true, "none": S * R[:, None], "optimal": S * (R - b)[:, None], "prob": probs, "b": b}


def within_90(terms, true, probs):
    """Probability that a per-episode term points within 90 degrees of the true gradient."""
    return float(probs @ (terms @ true > 0))


# ------------------------------------------------------------------ Fig. 3.2

def lqr_1d(gamma):
    return LinearQuadratic([[1.0]], [1.0], [[1.0]], 1.0, [[1.0]], None, gamma=gamma, horizon=None, sim_horizon=10)


def lqr_2d(gamma):
    return LinearQuadratic(np.diag([1.0, 2.0]), [2.0, 1.0], np.eye(2), 1.0, np.eye(2), None, gamma=gamma,
                           horizon=None, sim_horizon=10)


def fig32(gammas=np.linspace(0.05, 0.99, 40)):
    """k*(gamma) for the 1-D (40,) and the 2-D (40, 2) problem."""
    return gammas, np.array([lqr_1d(g).optimal_gain()[0] for g in gammas]), \
        np.array([lqr_2d(g).optimal_gain() for g in gammas])


# ------------------------------------------------------------------ Fig. 3.3

def q_and_advantage(p: LinearQuadratic, k, sigma):
    """Closed-form Q^pi(x, u) and A^pi(x, u) of a 1-D discounted LQR (reward -(Q x^2 + R u^2))
    for u ~ N(k x, sigma^2): V(x) = -P x^2 - c; Q = r + gamma E V(x'); A = Q - E_u Q."""
    P = float(p.value_matrix(np.atleast_1d(k))[0, 0])
    a, b, g = float(p.A[0, 0]), float(p.b[0]), p.gamma
    Wn = float(p.W[0, 0])

    def Q(x, u):  # the constants of V cancel in A; kept out of Q too
        return -(p.Q[0, 0] * x**2 + p.R * u**2) - g * (P * (a * x + b * u) ** 2 + P * Wn)

    def A(x, u):
        EQ = -(p.Q[0, 0] * x**2 + p.R * ((k * x) ** 2 + sigma**2)) - g * P * ((a * x + b * k * x) ** 2 + b**2 * sigma**2
                                                                              + Wn)
        return Q(x, u) - EQ

    return Q, A


def hessian_2d(f, x0=0.3, u0=-0.2, h=1e-4):
    """Hessian of a quadratic f(x, u) by central differences (exact for quadratics)."""
    H = np.empty((2, 2))
    e = np.eye(2) * h
    z = np.array([x0, u0])
    for i in range(2):
        for j in range(2):
            H[i, j] = (f(*(z + e[i] + e[j])) - f(*(z + e[i] - e[j])) - f(*(z - e[i] + e[j])) + f(*(z - e[i] - e[j]))) \
                / (4 * h * h)
    return H


# ------------------------------------------------------------------ Fig. 3.4

def two_state_mdp():
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[1, 0, 1] = 1.0  # action 0: stay
    P[0, 1, 1] = P[1, 1, 0] = 1.0  # action 1: switch
    return RandomMDP(P, np.array([[1.0, 0.0], [2.0, 0.0]]), np.array([0.9, 0.1]), gamma=0.95)


def _mdp_theta(h):
    return np.array([h[0], 0.0, h[1], 0.0])  # logits: stay = h_x, switch = 0


def mdp_grads(h):
    """(J, vanilla, natural) in the two stay-logits h (2,)."""
    m = two_state_mdp()
    th = _mdp_theta(h)
    idx = [0, 2]
    g = m.gradient(th)[idx]
    F = m.fisher(th)[np.ix_(idx, idx)]
    return m.expected_return(th), g, np.linalg.solve(F, g)


def lqr_grads(z):
    """(J, vanilla, natural) in (k, sigma) for the 1-D LQR of Fig. 3.3/3.4 (gamma = 0.95)."""
    p = lqr_1d(0.95)
    k, s = z
    th = np.array([k, np.log(s)])
    g_xi = p.gradient(th)
    F_xi = p.fisher(th)
    D = np.diag([1.0, 1.0 / s])  # d(k, xi)/d(k, sigma) with xi = log sigma
    g = D @ g_xi
    F = D @ F_xi @ D
    return p.expected_return(th), g, np.linalg.solve(F, g)


def steps_to_target(grads, z0, target, *, step=0.02, max_steps=5000, natural=True, bounds=None):
    """Normalised steps of length ``step`` along the vanilla or natural gradient until J >= target."""
    z = np.array(z0, float)
    for n in range(max_steps):
        J, g, w = grads(z)
        if J >= target:
            return n
        d = w if natural else g
        z = z + step * d / np.linalg.norm(d)
        if bounds is not None:
            z = np.clip(z, bounds[0], bounds[1])
    return np.inf


def lqr_target():
    p = lqr_1d(0.95)
    k = p.optimal_gain()[0]
    J0 = lqr_grads((-0.2, 1.0))[0]
    Jstar = p.expected_return(np.array([k, np.log(0.05)]))
    return k, J0 + 0.95 * (Jstar - J0)


def flow_table():
    """Steps from a grid of starts, both flows: LQR until 95 % of the way to the best return
    ("lqr-return") and until the gain is within 5 % of k* ("lqr-gain"); the two-state MDP
    until 95 % of the way to the best return ("mdp")."""
    k_star, tgt_lqr = lqr_target()
    box = ([-1.9, 0.05], [-0.05, 2.0])  # k < 0 (stable), sigma >= 0.05
    lqr_starts = [(k, s) for k in (-0.3, -0.5, -0.7) for s in (0.3, 0.6, 1.0)]

    def gain_gap(z):
        _, g, w = lqr_grads(z)
        return -abs(z[0] - k_star) / abs(k_star), g, w

    out = {}
    for kind, fn, tgt in (("lqr-return", lqr_grads, tgt_lqr), ("lqr-gain", gain_gap, -0.05)):
        out[kind] = [(z, steps_to_target(fn, z, tgt, natural=False, bounds=box),
                      steps_to_target(fn, z, tgt, natural=True, bounds=box)) for z in lqr_starts]
    Jbest = mdp_grads((8.0, 8.0))[0]
    mdp_starts = [(a, b) for a in (1.0, 2.0, 3.0) for b in (-3.0, -2.0, -1.0)]
    J0 = np.median([mdp_grads(z)[0] for z in mdp_starts])
    tgt = J0 + 0.95 * (Jbest - J0)
    out["mdp"] = [(z, steps_to_target(mdp_grads, z, tgt, step=0.05, natural=False, max_steps=20000),
                   steps_to_target(mdp_grads, z, tgt, step=0.05, natural=True, max_steps=20000)) for z in mdp_starts]
    return out


# ------------------------------------------------------------------ study

def run(seeds=0, out="runs/studies", workers=1, quick=False):
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    f31 = fig31()
    gam, k1, k2 = fig32()
    ft = flow_table()
    res = {"fig31": {"true": f31["true"].tolist(), "within90_none": within_90(f31["none"], f31["true"], f31["prob"]),
                     "within90_optimal": within_90(f31["optimal"], f31["true"], f31["prob"]), "b": f31["b"]},
           "fig32": {"gamma": gam.tolist(), "k_1d": k1.tolist(), "k_2d": k2.tolist()},
           "fig34": {kind: [{"start": list(z), "vanilla": v, "natural": n} for z, v, n in rows]
                     for kind, rows in ft.items()}}
    (outp / f"{NAME}.json").write_text(json.dumps(res, indent=1, default=float))
    _plot(outp, command_line(NAME, 0, out), f31, (gam, k1, k2))
    text = summary(out)
    (outp / f"{NAME}_summary.txt").write_text(text + "\n")
    return text


def _load(out):
    return json.loads((Path(out) / f"{NAME}.json").read_text())


def summary(out):
    r = _load(out)
    f = r["fig31"]
    lines = [f"# {NAME}",
             f"Fig. 3.1: P(per-episode term within 90 deg of the true gradient): no baseline {f['within90_none']:.2f}, "
             f"optimal baseline (b = {f['b']:.3f}) {f['within90_optimal']:.2f}",
             f"Fig. 3.2: 1-D k*(gamma) from {r['fig32']['k_1d'][0]:.3f} (gamma 0.05) to {r['fig32']['k_1d'][-1]:.3f} "
             f"(gamma 0.99); 2-D k* from {np.round(r['fig32']['k_2d'][0], 3).tolist()} to "
             f"{np.round(r['fig32']['k_2d'][-1], 3).tolist()}"]
    goal = {"lqr-return": "95 % of the way to the best return", "lqr-gain": "a gain within 5 % of k*",
            "mdp": "95 % of the way to the best return"}
    for kind, rows in r["fig34"].items():
        v = np.array([x["vanilla"] for x in rows], float)
        n = np.array([x["natural"] for x in rows], float)
        lines.append(f"Fig. 3.4 ({kind}): steps to {goal[kind]}, median vanilla "
                     f"{np.median(v):.0f} vs natural {np.median(n):.0f}; natural fewer on "
                     f"{int(np.sum(n < v))}/{len(v)} starts")
    return "\n".join(lines)


def claims(out):
    r = _load(out)
    f = r["fig31"]
    cl = [Claim("Fig. 3.1", "a zero baseline results into gradients in all directions while a smartly chosen one "
                "secures that the gradient estimate always correlates with the true gradient",
                "with the optimal baseline every per-episode term lies within 90 deg of the true gradient; "
                "without a baseline only half do",
                f"P(within 90 deg): {f['within90_none']:.2f} without, {f['within90_optimal']:.2f} with the optimal "
                f"baseline", "closed form (all four outcomes)",
                f["within90_optimal"] == 1.0 and abs(f["within90_none"] - 0.5) < 1e-12, "reproduced")]
    k1 = np.array(r["fig32"]["k_1d"])
    spread = float((k1.max() - k1.min()) / abs(k1[-1]))
    cl.append(Claim("Fig. 3.2", "the discount rate affects the optimal controller parameters",
                    "k*(gamma) of the 1-D LQR changes by more than 50 % of k*(0.99) over gamma in [0.05, 0.99]",
                    f"k* from {k1[0]:.3f} to {k1[-1]:.3f} (range {100 * spread:.0f} % of k*(0.99))",
                    "closed form (discounted Riccati; checked against numerical optimisation in the tests)",
                    spread > 0.5, "reproduced"))
    p = lqr_1d(0.95)
    Q, A = q_and_advantage(p, -0.3, 0.5)
    eq, ea = np.linalg.eigvalsh(hessian_2d(Q)), np.linalg.eigvalsh(hessian_2d(A))
    ok = bool(np.all(eq < 0) and ea[0] < 0 < ea[1])
    cl.append(Claim("Fig. 3.3", "[Q and A] have very little structure in common as one is bowl while the other is a "
                    "saddle", "Q^pi is concave in (x, u) (a bowl of the cost) and A^pi is indefinite (a saddle)",
                    f"Hessian eigenvalues: Q {np.round(eq, 3).tolist()}, A {np.round(ea, 3).tolist()}",
                    "closed form", ok, "reproduced" if ok else "refuted"))
    goal = {"lqr-return": "95 % of the way to the best return", "lqr-gain": "a gain within 5 % of k*",
            "mdp": "95 % of the way to the best return"}
    for kind in ("lqr-return", "lqr-gain", "mdp"):
        rows = r["fig34"][kind]
        v = np.array([x["vanilla"] for x in rows], float)
        n = np.array([x["natural"] for x in rows], float)
        k = int(np.sum(n < v))
        cl.append(Claim(f"Fig. 3.4 ({'two-state MDP' if kind == 'mdp' else 'LQR'})",
                        "the natural gradient has faster convergence and avoids premature convergence of "
                        "'vanilla gradients'",
                        f"with equal step lengths the natural flow reaches {goal[kind]} in fewer steps from "
                        f"{k}/{len(v)} starts",
                        f"median steps vanilla {np.median(v):.0f}, natural {np.median(n):.0f}",
                        "deterministic flows from a grid of starts", k == len(v),
                        "reproduced" if k == len(v) else ("partly" if k > len(v) / 2 else "refuted")))
    return cl


def _plot(outp, title, f31, f32):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 4, figsize=(18, 8.5))
    # 3.1
    for a, key, lab in ((ax[0, 0], "none", "no baseline"), (ax[0, 1], "optimal", "optimal baseline (Thm 5)")):
        T = f31[key]
        for t, pr in zip(T, f31["prob"]):
            a.arrow(0, 0, t[0], t[1], width=0.01 * np.abs(T).max(), alpha=0.4 + pr, color="C0", length_includes_head=True)
        g = f31["true"] / np.linalg.norm(f31["true"]) * np.abs(T).max()
        a.arrow(0, 0, g[0], g[1], width=0.015 * np.abs(T).max(), color="C3", length_includes_head=True)
        a.set_title(f"Fig. 3.1: per-episode terms, {lab} (red: true gradient)", fontsize=8)
        a.set_aspect("equal")
        lim = 1.2 * np.abs(T).max()
        a.set_xlim(-lim, lim)
        a.set_ylim(-lim, lim)
        a.grid(alpha=0.3)
    # 3.2
    gam, k1, k2 = f32
    ax[0, 2].plot(gam, k1)
    ax[0, 2].set_xlabel("discount gamma")
    ax[0, 2].set_ylabel("optimal gain k*")
    ax[0, 2].set_title("Fig. 3.2 (a): 1-D LQR A = b = Q = R = 1", fontsize=8)
    sc = ax[0, 3].scatter(k2[:, 0], k2[:, 1], c=gam, cmap="viridis")
    fig.colorbar(sc, ax=ax[0, 3], label="gamma")
    ax[0, 3].set_xlabel("k1*")
    ax[0, 3].set_ylabel("k2*")
    ax[0, 3].set_title("Fig. 3.2 (b): 2-D LQR, k*(gamma)", fontsize=8)
    # 3.3
    p = lqr_1d(0.95)
    Qf, Af = q_and_advantage(p, -0.3, 0.5)
    xs, us = np.meshgrid(np.linspace(-2, 2, 60), np.linspace(-2, 2, 60))
    for a, f, lab in ((ax[1, 0], Qf, "Q^pi(x, u)"), (ax[1, 1], Af, "A^pi(x, u)")):
        cs = a.contourf(xs, us, f(xs, us), 30, cmap="RdBu_r")
        fig.colorbar(cs, ax=a)
        a.set_xlabel("x")
        a.set_ylabel("u")
        a.set_title(f"Fig. 3.3: {lab}, 1-D LQR, k = -0.3, sigma = 0.5", fontsize=8)
    # 3.4
    ks, ss = np.meshgrid(np.linspace(-1.5, -0.1, 12), np.linspace(0.1, 1.0, 10))
    V = np.array([[lqr_grads((k, s))[1:] for k, s in zip(kr, sr)] for kr, sr in zip(ks, ss)])
    for a, j, lab in ((ax[1, 2], 0, "vanilla"), (ax[1, 2], 1, "natural")):
        d = V[:, :, j]
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        a.quiver(ks, ss, d[..., 0], d[..., 1], color="C0" if j == 0 else "C3", alpha=0.8, label=lab)
    ax[1, 2].axvline(lqr_target()[0], color="k", ls=":")
    ax[1, 2].set_xlabel("k")
    ax[1, 2].set_ylabel("sigma")
    ax[1, 2].legend(fontsize=7)
    ax[1, 2].set_title("Fig. 3.4 (a, b): LQR, vanilla (blue) vs natural (red), normalised", fontsize=8)
    h1, h2 = np.meshgrid(np.linspace(-4, 4, 12), np.linspace(-4, 4, 12))
    W = np.array([[mdp_grads((a1, a2))[1:] for a1, a2 in zip(r1, r2)] for r1, r2 in zip(h1, h2)])
    for j in (0, 1):
        d = W[:, :, j]
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        ax[1, 3].quiver(h1, h2, d[..., 0], d[..., 1], color="C0" if j == 0 else "C3", alpha=0.8)
    ax[1, 3].set_xlabel("logit of staying in state 1")
    ax[1, 3].set_ylabel("logit of staying in state 2")
    ax[1, 3].set_title("Fig. 3.4 (c, d): two-state MDP, vanilla (blue) vs natural (red)", fontsize=8)
    fig.suptitle(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(outp / f"{NAME}.png", dpi=100)
    plt.close(fig)
