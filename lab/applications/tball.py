"""T-ball (proposal Fig. 3.9): imitate a teacher's swing, then learn to hit the ball far.

The teacher's demonstration (`teacher_swing`) is a joint-space swing of the Panda holding a
bat, minimum jerk from the wind-up posture through the ball to the follow-through, 2.2 s
long; the teacher swung for a lower tee, so at the ball the bat passes ``TEACHER_HIGH`` rad of
shoulder higher than it should. Its DMP (`imitation`: joints 0-5, five basis
functions each, fixed amplitude) is what `skills/tball.yaml` holds; run as is, the bat
grazes the top of the ball and it barely leaves the tee — imitation alone fails.

`motorik learn skills/tball.yaml --algo enac|power|pibb` (or this study) refines the
swing's 30 DMP weights and its duration (a learnable of the skill); the return is the
ball's flight along +y (`learning:` of the skill) minus effort and contact/limit penalties.

The study runs every algorithm for ``--seeds`` seeds and ``--rollouts`` rollouts each,
records the distance of the noise-free mean after every update, and writes under ``--out``:
``tball_learning.csv`` (algo, seed, rollouts, distance), ``tball_learning.png`` (median and
range over seeds vs rollouts), and ``tball.learned.yaml`` (the best learned skill, weights
written into the file) with ``result.json``. Target: the learned swing sends the ball at
least 3x as far as the imitation within 500 rollouts, median over 5 seeds.

On a shared machine run one algorithm at a time (``--algos enac --out runs/tball/enac``, ...)
and join them with ``--merge runs/tball/enac runs/tball/power runs/tball/pibb --out runs/tball``.

Usage: python -m lab.applications.tball [--seeds 5] [--rollouts 500] [--workers 2]
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import time

import numpy as np

from lab.plots import save_figure

SKILL = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "skills", "tball.yaml"))
WINDUP = np.array([-1.2, 0.4, 0.0, -1.4, 0.0, 3.37, 0.785])  # [rad] the bat horizontal, wound back
FOLLOW = np.array([1.2, 0.4, 0.0, -1.4, 0.0, 3.37, 0.785])  # through the ball (q1 = 0) to the follow-through
SWING_JOINTS = (0, 1, 2, 3, 4, 5)
N_BASIS = 5
SWING_TIME = 2.2  # [s]
TEACHER_HIGH = -0.05  # [rad] of shoulder (joint 2) at the ball: the bat passes ~5 cm above its centre
ALGOS = ("enac", "power", "pibb")

__all__ = ["teacher_swing", "imitation", "learn_tball", "learned_source", "main"]


def teacher_swing(dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """The teacher's demonstration: ``(t (T,) [s], q (T, 7) [rad])``."""
    t = np.arange(0.0, SWING_TIME + dt / 2, dt)
    s = t / SWING_TIME
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    q = WINDUP + np.outer(mj, FOLLOW - WINDUP)
    q[:, 1] += TEACHER_HIGH * np.exp(-(((s - 0.5) / 0.15) ** 2))
    return t, q


def imitation():
    """The swing DMP fitted to the teacher (joints `SWING_JOINTS`, fixed amplitude)."""
    from motorik.primitives import DiscreteDMP

    t, q = teacher_swing()
    return DiscreteDMP.fit(t, q[:, list(SWING_JOINTS)], n_basis=N_BASIS, goal_scaling=False)


def _algorithm(name: str, theta0, sigma, K: int, seed: int, lr: float):
    """The learner by name through the product's registry, with a batch of at least the
    registry's minimum for it (eNAC and PI^BB need two rollouts per update)."""
    from motorik.learners import make_algorithm
    from motorik.learners.algorithms import MIN_SAMPLES

    return make_algorithm(name, theta0, sigma, n_samples=max(K, MIN_SAMPLES[name]), seed=seed, learning_rate=lr)


def learn_tball(algo: str, seed: int, *, rollouts: int = 500, batch: int | None = None, sigma: float = 0.15,
                lr: float = 0.5, workers: int = 1, ray: str | None = None, skill_path: str = SKILL, progress=None):
    """Learn the T-ball swing with one algorithm and seed.

    Returns ``(curve, theta, rollout)``: curve = list of (rollouts used, distance of the mean
    [m], return of the mean), the learned parameters (P,), the `WorldRollout`.
    """
    from motorik.learners import BoundedSearch

    from motorik.runtime.learning.world_episodes import WorldEpisodes, WorldRollout

    rollout = WorldRollout(skill_path)
    P = rollout.n_params
    K = batch or {"enac": P + 2, "power": 10, "pibb": 10}[algo]
    span = rollout.high - rollout.low
    sig = sigma * np.where(np.isfinite(span), span, 1.0) / 2  # a fraction of each half-range
    learner = BoundedSearch(_algorithm(algo, rollout.theta0, sig, K, seed, lr), rollout.low, rollout.high)
    first = rollout.run(rollout.theta0)
    curve = [(0, first.terms.get("distance", 0.0), first.ret)]
    used = 0
    with WorldEpisodes(rollout, workers=workers, seed=seed, ray=ray) as episodes:
        while used + K <= rollouts:
            thetas = learner.ask()
            returns = episodes.evaluate(thetas)
            learner.tell(returns)
            used += len(thetas)
            mean = rollout.run(rollout.clip(learner.theta))
            curve.append((used, mean.terms.get("distance", 0.0), mean.ret))
            if progress is not None:
                progress(algo, seed, used, mean)
    return curve, rollout.clip(learner.theta), rollout


def learned_source(rollout, theta, header: str = "") -> str:
    """The skill source with ``theta`` (P,) written in: learnables' initial values and the
    named primitives' weight rows (repr floats, so it loads to the same parameters); ``header``
    becomes a first comment line."""
    from motorik.tasks import learned_skill_source

    from motorik.runtime.learning.world_episodes import weights_source

    theta = rollout.clip(theta)
    k = len(rollout.param_names)
    text = learned_skill_source(rollout.source, dict(zip(rollout.param_names, theta[:k].tolist())), rollout.file)
    weights, j = {}, k
    for p, size in rollout.weight_prims:
        weights[p] = theta[j: j + size]
        j += size
    text = weights_source(text, weights, rollout.file)
    return (f"# {header}\n" if header else "") + text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algos", default=",".join(ALGOS))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + seeds - 1 (to add seeds later)")
    ap.add_argument("--rollouts", type=int, default=500)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--lr", type=float, default=0.5,
                    help="enac: the step's KL size (fixed-length step in the Fisher metric; 1.0 jumped off the hit)")
    ap.add_argument("--ray", default=None, help="run the episodes on Ray: 'local' or a cluster address")
    ap.add_argument("--out", default=os.path.join("runs", "tball"))
    ap.add_argument("--merge", nargs="+", metavar="DIR", default=None,
                    help="no learning: join the tball_learning.csv of studies run one algorithm at a time into --out")
    args = ap.parse_args(argv)
    if args.merge:
        return merge(args.merge, args.out)
    from tqdm import tqdm

    from motorik.tasks import loads_skill

    os.makedirs(args.out, exist_ok=True)
    algos = [a for a in args.algos.split(",") if a]
    rows, best = [], None
    w0 = time.perf_counter()
    bar = tqdm(total=len(algos) * args.seeds * args.rollouts, unit="rollout", mininterval=2.0)
    last = {}

    def progress(algo, seed, used, mean):
        bar.update(used - last.get((algo, seed), 0))
        last[(algo, seed)] = used
        bar.set_postfix_str(f"{algo} seed {seed}: {mean.terms.get('distance', 0):.2f} m")

    imitation_distance = None
    for algo in algos:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            curve, theta, rollout = learn_tball(algo, seed, rollouts=args.rollouts, workers=args.workers, ray=args.ray,
                                                lr=args.lr, progress=progress)
            imitation_distance = curve[0][1]
            rows += [(algo, seed, n, d, r) for n, d, r in curve]
            if best is None or curve[-1][1] > best[0]:
                best = (curve[-1][1], algo, seed, theta, rollout)
    bar.close()
    wall = time.perf_counter() - w0
    _write_csv(rows, os.path.join(args.out, "tball_learning.csv"))
    _plot(rows, algos, imitation_distance, os.path.join(args.out, "tball_learning.png"),
          f"python -m lab.applications.tball --algos {','.join(algos)} --first-seed {args.first_seed} "
          f"--seeds {args.seeds} --rollouts {args.rollouts} --lr {args.lr}")
    # the best learned skill, as a self-contained YAML (its weights written into the file)
    dist, best_algo, best_seed, theta, rollout = best
    text = learned_source(rollout, theta,
                          f"learned by python -m lab.applications.tball ({best_algo}, seed {best_seed}, {args.rollouts} "
                          f"rollouts): ball flight {imitation_distance:.3f} m -> {dist:.3f} m")
    learned_path = os.path.join(args.out, "tball.learned.yaml")
    loads_skill(text, name=learned_path, base_dir=os.path.dirname(SKILL))  # it loads
    with open(learned_path, "w", encoding="utf-8") as fh:
        fh.write(text)
    summary = summarize(rows, imitation_distance)
    result = {"imitation_distance": imitation_distance, "rollouts": args.rollouts, "seeds": args.seeds,
              "algos": summary, "best": {"algo": best_algo, "seed": best_seed, "distance": dist}, "wall_s": wall,
              "load_average": os.getloadavg()}
    with open(os.path.join(args.out, "result.json"), "w", encoding="utf-8") as fh:
        json.dump(result, fh, indent=2)
    _report(summary, imitation_distance)
    print(f"{wall:.0f} s wall; wrote {args.out}/tball_learning.csv, tball_learning.png, tball.learned.yaml, result.json")
    return 0


def summarize(rows, imitation_distance: float) -> dict:
    """Per algorithm: the mean swing's distance [m] after the last update of each seed, its
    median, min and max over seeds and the ratio of the median to the imitation's distance, and
    the best distance any update reached (rows: (algo, seed, rollouts, distance, return))."""
    summary = {}
    for algo in dict.fromkeys(a for a, *_ in rows):
        seeds = sorted({s for a, s, *_ in rows if a == algo})
        curves = [[(n, d) for a, s, n, d, _ in rows if a == algo and s == seed] for seed in seeds]
        last_d = [c[-1][1] for c in curves]
        med = float(np.median(last_d))
        summary[algo] = {"seeds": seeds, "rollouts": [c[-1][0] for c in curves], "final_distance_per_seed": last_d,
                         "median": med, "min": float(min(last_d)), "max": float(max(last_d)),
                         "best_distance_per_seed": [max(d for _, d in c) for c in curves],
                         "ratio_to_imitation": med / imitation_distance if imitation_distance > 0 else float("inf")}
    return summary


def _report(summary: dict, imitation_distance: float) -> None:
    print(f"imitation: the ball flies {imitation_distance:.3f} m")
    for algo, s in summary.items():
        ok = s["ratio_to_imitation"] >= 3.0
        print(f"{algo}: after {max(s['rollouts'])} rollouts, median over {len(s['seeds'])} seeds {s['median']:.3f} m "
              f"[{s['min']:.3f}, {s['max']:.3f}] = {s['ratio_to_imitation']:.2f}x the imitation (target >= 3x: "
              f"{'MET' if ok else 'NOT MET'}); per seed " + ", ".join(f"{d:.2f}" for d in s["final_distance_per_seed"]))


def _write_csv(rows, path: str) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["algo", "seed", "rollouts", "distance_m", "return"])
        w.writerows([(a, s, n, f"{d:.4f}", f"{r:.4f}") for a, s, n, d, r in rows])


def merge(dirs, out: str) -> int:
    """Join studies run one algorithm at a time (``--algos enac --out DIR``, ...) into one
    ``tball_learning.csv``/``.png`` and ``result.json`` under ``out``."""
    rows, imitation, parts = [], None, {}
    for d in dirs:
        with open(os.path.join(d, "tball_learning.csv"), encoding="utf-8") as fh:
            part = [(a, int(s), int(n), float(x), float(r)) for a, s, n, x, r in list(csv.reader(fh))[1:]]
        with open(os.path.join(d, "result.json"), encoding="utf-8") as fh:
            res = json.load(fh)
        if imitation is not None and abs(res["imitation_distance"] - imitation) > 1e-9:
            raise SystemExit(f"{d}: imitation distance {res['imitation_distance']} differs from {imitation}: "
                             "studies of different skills or code")
        imitation = res["imitation_distance"]
        parts[d] = {k: res.get(k) for k in ("rollouts", "seeds", "wall_s", "load_average")}
        rows += part
    os.makedirs(out, exist_ok=True)
    _write_csv(rows, os.path.join(out, "tball_learning.csv"))
    algos = list(dict.fromkeys(a for a, *_ in rows))
    _plot(rows, algos, imitation, os.path.join(out, "tball_learning.png"),
          "python -m lab.applications.tball --merge " + " ".join(dirs))
    summary = summarize(rows, imitation)
    with open(os.path.join(out, "result.json"), "w", encoding="utf-8") as fh:
        json.dump({"imitation_distance": imitation, "algos": summary, "parts": parts}, fh, indent=2)
    _report(summary, imitation)
    print(f"wrote {out}/tball_learning.csv, tball_learning.png, result.json")
    return 0


def _plot(rows, algos, imitation_distance, path, command):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for algo in algos:
        seeds = sorted({s for a, s, *_ in rows if a == algo})
        curves = [[(n, d) for a, s, n, d, _ in rows if a == algo and s == seed] for seed in seeds]
        n = np.array([x for x, _ in curves[0]])
        D = np.array([[d for _, d in c][: len(n)] for c in curves])
        line, = ax.plot(n, np.median(D, axis=0), label=f"{algo} (median of {len(seeds)} seeds)")
        ax.fill_between(n, D.min(axis=0), D.max(axis=0), color=line.get_color(), alpha=0.15)
    ax.axhline(imitation_distance, color="k", ls=":", label="imitation")
    ax.axhline(3 * imitation_distance, color="k", ls="--", lw=0.7, label="3x imitation")
    ax.set(xlabel="rollouts", ylabel="ball flight along +y [m]", title="T-ball: learning the swing (Fig. 3.9)")
    ax.legend(fontsize=8)
    save_figure(fig, path, command)


if __name__ == "__main__":
    raise SystemExit(main())
