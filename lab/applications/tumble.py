"""Box tumbling (skills/tumble_box.yaml): learn a push that tips the box, over randomised box poses.

Each learning episode draws the box's pose from the episode's random stream (`BoxPose`:
``±dx``, ``±dy`` [m] about the declared position, yaw ``±dyaw`` [rad]), so the learned
push (its force, height, length and duration: the skill's learnables) must work for any of
them. Success = the box ends on its next face (tipped 90° ± 0.25 rad) and at rest
(`world_episodes.Tumble`).

The study learns with PoWER (``--algo``) for ``--rollouts`` rollouts, then runs the initial
and the learned skill on ``--poses`` fixed random poses and writes under ``--out``:
``tumble_box.csv`` (pose, success, final tip, before/after), ``tumble_box.png`` (the box's
tip angle over time for every evaluation pose, before and after learning), the learning
curve ``tumble_learning.csv``, and ``tumble_box.learned.yaml``. Target: >= 80 % success
over 20 randomised poses after learning.

Usage: python -m lab.applications.tumble [--rollouts 120] [--poses 20] [--workers 1]
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import time
from dataclasses import dataclass

import numpy as np

from lab.plots import save_figure
from motorik.learners.algorithms import NAMES

SKILL = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "skills", "tumble_box.yaml"))
EVAL_SEED = 1000  # the evaluation poses come from SeedSequence(EVAL_SEED).spawn(n)

__all__ = ["BoxPose", "evaluate_poses", "learn_tumble", "main"]


@dataclass(frozen=True)
class BoxPose:
    """Randomises a box's pose after a reset: uniform ``±dx, ±dy`` [m] and yaw ``±dyaw`` [rad]
    about its declared pose (picklable: it travels to worker processes with the rollout)."""

    name: str = "box"
    dx: float = 0.02
    dy: float = 0.03
    dyaw: float = 0.25

    def __call__(self, sim, rng) -> None:
        spec = sim.objects[self.name].spec
        p = np.array(spec.position, float)
        p[0] += rng.uniform(-self.dx, self.dx)
        p[1] += rng.uniform(-self.dy, self.dy)
        rpy = np.array(spec.rpy, float)
        rpy[2] += rng.uniform(-self.dyaw, self.dyaw)
        sim.set_object_pose(self.name, p, rpy)


def _rollout(skill_path=SKILL, pose=BoxPose()):
    from motorik.runtime.learning.world_episodes import WorldRollout

    return WorldRollout(skill_path, settle=0.8, pose=pose)


def evaluate_poses(rollout, theta, n: int = 20, record: bool = False):
    """Run ``theta`` on ``n`` fixed random poses: list of (success, tip [rad], trace) with
    trace = (t (T,), tip (T,)) every 10 ms when ``record``."""
    seeds = np.random.SeedSequence(EVAL_SEED).spawn(n)
    out = []
    for s in seeds:
        trace_t, trace_tip = [], []
        rng = np.random.default_rng(s)
        holder = {}

        def on_tick(rt, r, holder=holder):
            if record and int(round(r.t / rt.config.dt)) % 10 == 0:
                _, R = rt.sim.object_pose("box")
                if "R0" not in holder:
                    holder["R0"] = R
                c = float(np.clip((R @ holder["R0"].T)[2, 2], -1.0, 1.0))
                trace_t.append(r.t)
                trace_tip.append(float(np.arccos(c)))

        res = rollout.run(theta, rng, on_tick=on_tick if record else None)
        out.append((bool(res.terms.get("success", False)), float(res.terms.get("tip", 0.0)),
                    (np.array(trace_t), np.array(trace_tip))))
    return out


def learn_tumble(*, algo: str = "power", rollouts: int = 120, batch: int = 8, sigma: float = 0.12, seed: int = 0,
                 workers: int = 1, ray: str | None = None, progress=None):
    """Learn the push; returns (curve [(rollouts, mean return of the batch)], theta, rollout)."""
    from motorik.learners import BoundedSearch

    from .tball import _algorithm
    from motorik.runtime.learning.world_episodes import WorldEpisodes

    rollout = _rollout()
    span = rollout.high - rollout.low
    learner = BoundedSearch(_algorithm(algo, rollout.theta0, sigma * span, batch, seed, 0.5), rollout.low, rollout.high)
    curve = []
    used = 0
    with WorldEpisodes(rollout, workers=workers, seed=seed, ray=ray) as episodes:
        while used + batch <= rollouts:
            thetas = learner.ask()
            returns = episodes.evaluate(thetas)
            learner.tell(returns)
            used += len(thetas)
            curve.append((used, float(np.mean(returns))))
            if progress is not None:
                progress(used, curve[-1][1], rollout.clip(learner.theta))
    return curve, rollout.clip(learner.theta), rollout


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="power", choices=NAMES)
    ap.add_argument("--rollouts", type=int, default=120)
    ap.add_argument("--poses", type=int, default=20)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--ray", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=os.path.join("runs", "tumble_box"))
    args = ap.parse_args(argv)
    from tqdm import tqdm

    from motorik.tasks import learned_skill_source, loads_skill

    os.makedirs(args.out, exist_ok=True)
    w0 = time.perf_counter()
    bar = tqdm(total=args.rollouts, unit="rollout", mininterval=2.0)
    done = {"n": 0}

    def progress(used, mean, theta):
        bar.update(used - done["n"])
        done["n"] = used
        bar.set_postfix_str(f"mean return {mean:.3f}")

    curve, theta, rollout = learn_tumble(algo=args.algo, rollouts=args.rollouts, seed=args.seed, workers=args.workers,
                                         ray=args.ray, progress=progress)
    bar.close()
    before = evaluate_poses(rollout, rollout.theta0, args.poses, record=True)
    after = evaluate_poses(rollout, theta, args.poses, record=True)
    wall = time.perf_counter() - w0
    rate0 = sum(s for s, _, _ in before) / len(before)
    rate1 = sum(s for s, _, _ in after) / len(after)
    with open(os.path.join(args.out, "tumble_box.csv"), "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["pose", "success_before", "tip_before_rad", "success_after", "tip_after_rad"])
        for i, ((s0, t0, _), (s1, t1, _)) in enumerate(zip(before, after)):
            w.writerow([i, int(s0), f"{t0:.4f}", int(s1), f"{t1:.4f}"])
    with open(os.path.join(args.out, "tumble_learning.csv"), "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["rollouts", "mean_return"])
        w.writerows(curve)
    _plot(before, after, rate0, rate1, os.path.join(args.out, "tumble_box.png"),
          f"python -m lab.applications.tumble --rollouts {args.rollouts} --poses {args.poses}")
    k = len(rollout.param_names)
    values = dict(zip(rollout.param_names, theta[:k].tolist()))
    text = (f"# learned by python -m lab.applications.tumble ({args.algo}, {args.rollouts} rollouts): success "
            f"{100 * rate0:.0f} % -> {100 * rate1:.0f} % over {args.poses} random box poses\n"
            + learned_skill_source(rollout.source, values, rollout.file))
    path = os.path.join(args.out, "tumble_box.learned.yaml")
    loads_skill(text, name=path, base_dir=os.path.dirname(SKILL))
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    with open(os.path.join(args.out, "result.json"), "w", encoding="utf-8") as fh:
        json.dump({"success_before": rate0, "success_after": rate1, "poses": args.poses, "rollouts": args.rollouts,
                   "initial": dict(zip(rollout.names, rollout.theta0.tolist())), "learned": values, "wall_s": wall}, fh,
                  indent=2)
    print(f"initial push {_fmt(rollout.names, rollout.theta0)}: success {100 * rate0:.0f} % over {args.poses} poses")
    print(f"learned push {_fmt(rollout.names, theta)}: success {100 * rate1:.0f} % (target >= 80 %: "
          f"{'MET' if rate1 >= 0.8 else 'NOT MET'})")
    print(f"{wall:.0f} s wall; wrote {args.out}/tumble_box.csv, tumble_box.png, tumble_learning.csv, tumble_box.learned.yaml")
    return 0


def _fmt(names, values) -> str:
    return ", ".join(f"{n}={v:.3f}" for n, v in zip(names, values))


def _plot(before, after, rate0, rate1, path, command):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, runs, title in ((axes[0], before, f"before learning: {100 * rate0:.0f} % tumbled"),
                            (axes[1], after, f"after learning: {100 * rate1:.0f} % tumbled")):
        for ok, _, (t, tip) in runs:
            ax.plot(t, np.degrees(tip), color="tab:green" if ok else "tab:red", lw=0.8, alpha=0.8)
        ax.axhline(90, color="k", lw=0.5, ls="--")
        ax.set(xlabel="t [s]", title=title)
    axes[0].set_ylabel("box tip angle (up axis vs start) [deg]")
    save_figure(fig, path, command)


if __name__ == "__main__":
    raise SystemExit(main())
