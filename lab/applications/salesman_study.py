"""The motorized travelling salesman from imitation (proposal Fig. 2.3), end to end.

1. A teacher demonstrates four strokes with stops: from rest to the points a, b, c, d of
   `skills/travelling_salesman.yaml` (the hand in a vertical plane in front of the robot),
   each a minimum-jerk joint motion (the joint postures by inverse kinematics) followed by a
   0.5 s stop; sampled at 100 Hz with 0.2 mrad noise, written as a CSV demonstration.
2. ``motorik segment demo.csv --robot panda`` parses it into a sequential skill: one
   primitive per stroke, switched at learnable phases (1.0: the teacher's stops).
3. The skill gets a ``learning:`` block: the switch phases and each stroke's duration (a
   ``learn()`` reset of its ``tau``) are learned with PoWER; the return is
   ``−(time + jerk + distance to the four points)`` (reward kind ``tour``, world_episodes).
4. Imitation and learned skill are run on the real tick and compared: time to finish,
   ∫|d³q/dt³|² dt, closest approach to each point; PNG of the hand paths before/after.

The proposal's claim: the learned skill cuts corners smoothly (co-articulation) and
finishes faster than the stop-and-go imitation.

Usage: python -m lab.applications.salesman_study [--rollouts 160] [--out runs/salesman]
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import time

import numpy as np

from lab.plots import save_figure

POINTS = {"a": (0.50, -0.15, 0.55), "b": (0.50, 0.15, 0.55), "c": (0.55, 0.15, 0.35), "d": (0.55, -0.15, 0.35)}
STROKE = 1.2  # [s] each demonstrated stroke
STOP = 0.5  # [s] the teacher rests at each point
REWARD = {"time": 1.0, "jerk": 1.0e-5, "via": 400.0}

__all__ = ["ik", "demonstration", "segmented_skill", "learning_skill", "main"]


def ik(model, x, q0, frame: str = "panda_hand", iters: int = 200) -> np.ndarray:
    """Joint positions (nv,) putting ``frame`` at ``x`` (3,) [m]: damped least squares from
    ``q0``, the null space pulled back to ``q0`` (the same posture family for every point)."""
    q = np.array(q0, float)
    for _ in range(iters):
        e = np.asarray(x, float) - model.frame_position(q, frame)
        if np.linalg.norm(e) < 1e-7:
            break
        J = model.frame_jacobian(q, frame)[:3]
        Jp = J.T @ np.linalg.inv(J @ J.T + 1e-6 * np.eye(3))
        q = q + Jp @ e + (np.eye(len(q)) - Jp @ J) @ (0.1 * (np.asarray(q0) - q))
    return q


def demonstration(model, dt: float = 0.01, noise: float = 2e-4, seed: int = 0):
    """``(t (T,), q (T, 7))``: rest -> a -> b -> c -> d, minimum-jerk strokes with stops."""
    q_rest = model.q_rest
    keys = [q_rest] + [ik(model, POINTS[k], q_rest) for k in "abcd"]
    n_stroke, n_stop = int(round(STROKE / dt)), int(round(STOP / dt))
    rows = [np.repeat(keys[0][None], n_stop, axis=0)]
    for qa, qb in zip(keys[:-1], keys[1:]):
        s = np.arange(1, n_stroke + 1) / n_stroke
        mj = 10 * s**3 - 15 * s**4 + 6 * s**5
        rows.append(qa + np.outer(mj, qb - qa))
        rows.append(np.repeat(qb[None], n_stop, axis=0))
    q = np.concatenate(rows)
    q = q + np.random.default_rng(seed).normal(0.0, noise, q.shape)
    return np.arange(len(q)) * dt, q


def segmented_skill(out: str, robot) -> str:
    """Write the demonstration CSV and run ``motorik segment`` on it (the command, in a child
    process: the learning room does not import the CLI); returns the skill path."""
    import subprocess
    import sys

    os.makedirs(out, exist_ok=True)
    t, q = demonstration(robot.model)
    demo = os.path.join(out, "salesman_demo.csv")
    with open(demo, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t", *robot.model.joint_names])
        for ti, qi in zip(t, q):
            w.writerow([f"{ti:.3f}", *(f"{v:.6f}" for v in qi)])
    path = os.path.join(out, "salesman_imitation.yaml")
    cmd = [sys.executable, "-m", "motorik.runtime.cli", "segment", demo, "--library", os.path.join(out, "library"),
           "--out", path, "--robot", robot.name, "--plot", os.path.join(out, "salesman_segments.png")]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"motorik segment {demo} failed ({done.returncode}): {done.stderr.strip() or done.stdout.strip()}")
    return path


def learning_skill(path: str, out_path: str) -> str:
    """The segmented skill made learnable in its strokes and rests, plus a ``learning:`` block
    (written to ``out_path``): each stroke's duration ``tau_k`` (a reset of its ``tau`` on the
    edge that starts it) and each demonstrated rest, ``rest_k`` (the timeout of the hold mode
    `motorik segment` wrote for it), join the switch phases ``switch_k`` it declared."""
    import yaml

    from motorik.tasks import load_skill

    sk = load_skill(path)
    spec = yaml.safe_load(sk.source)
    modes = spec["automaton"]["modes"]
    prims = spec["primitives"]
    learnable = spec.setdefault("learnable", {})
    order = [spec["automaton"]["start"]]
    while True:
        exits = modes[order[-1]].get("exits") or []
        nxt = exits[0]["to"] if exits else None
        if nxt is None or nxt == "end" or nxt in order:
            break
        order.append(nxt)
    n_stroke = n_rest = 0
    for i, name in enumerate(order):
        mode = modes[name]
        prim = mode["active"][0]
        if "file" in prims.get(prim, {}):  # a stroke: its duration
            n_stroke += 1
            T = float(prims[prim]["duration"])
            learnable[f"tau_{n_stroke}"] = {"init": T, "low": round(0.5 * T, 6), "high": round(1.5 * T, 6)}
            reset = {prim: {"tau": f"tau_{n_stroke}"}}
            if i == 0:
                mode["reset"] = reset
            else:
                modes[order[i - 1]]["exits"][0]["reset"] = reset
        guard = mode["exits"][0]["when"] if mode.get("exits") else None
        if isinstance(guard, dict) and set(guard) == {"timeout"} and isinstance(guard["timeout"], (int, float)):
            n_rest += 1  # a demonstrated rest: how long to hold it
            rest = float(guard["timeout"])
            learnable[f"rest_{n_rest}"] = {"init": rest, "low": 0.0, "high": rest}
            mode["exits"][0]["when"] = {"timeout": f"rest_{n_rest}"}
    spec["constants"] = {k: list(v) for k, v in POINTS.items()}
    spec["learning"] = {"reward": {"kind": "tour", "frame": "panda_hand", "points": list("abcd"), **REWARD},
                        "max_duration": 15.0}
    text = yaml.safe_dump(spec, sort_keys=False, default_flow_style=None, width=120)
    with open(out_path, "w", encoding="utf-8") as fh:
        fh.write(text)
    load_skill(out_path)  # it validates
    return out_path


def _trace(rollout, theta):
    hand = []
    res = rollout.run(theta, on_tick=lambda rt, r: hand.append(rt.model.frame_position(r.q, "panda_hand")))
    return res, np.array(hand)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=160)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--sigma", type=float, default=0.08)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=os.path.join("runs", "salesman"))
    args = ap.parse_args(argv)
    from tqdm import tqdm

    from motorik.learners import BoundedSearch
    from motorik.robots import load_robot
    from motorik.tasks import learned_skill_source, loads_skill

    from .tball import _algorithm
    from motorik.runtime.learning.world_episodes import WorldEpisodes, WorldRollout

    w0 = time.perf_counter()
    robot = load_robot("panda")
    path = segmented_skill(args.out, robot)
    lpath = learning_skill(path, os.path.join(args.out, "salesman_learning.yaml"))
    rollout = WorldRollout(lpath)
    span = rollout.high - rollout.low
    learner = BoundedSearch(_algorithm("power", rollout.theta0, args.sigma * span, args.batch, args.seed, 0.5),
                            rollout.low, rollout.high)
    curve, used = [], 0
    bar = tqdm(total=args.rollouts, unit="rollout", mininterval=2.0)
    with WorldEpisodes(rollout, workers=args.workers, seed=args.seed) as episodes:
        while used + args.batch <= args.rollouts:
            thetas = learner.ask()
            returns = episodes.evaluate(thetas)
            learner.tell(returns)
            used += len(thetas)
            curve.append((used, float(np.mean(returns)), float(np.max(returns))))
            bar.update(len(thetas))
    bar.close()
    theta = rollout.clip(learner.theta)
    before, path0 = _trace(rollout, rollout.theta0)
    after, path1 = _trace(rollout, theta)
    wall = time.perf_counter() - w0
    with open(os.path.join(args.out, "salesman_learning.csv"), "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["rollouts", "mean_return", "best_return"])
        w.writerows(curve)
    k = len(rollout.param_names)
    values = dict(zip(rollout.param_names, theta[:k].tolist()))
    text = (f"# learned by python -m lab.applications.salesman_study ({args.rollouts} rollouts): time "
            f"{before.terms['time']:.2f} s -> {after.terms['time']:.2f} s\n"
            + learned_skill_source(rollout.source, values, rollout.file))
    lp = os.path.join(args.out, "salesman.learned.yaml")
    loads_skill(text, name=lp, base_dir=args.out)
    with open(lp, "w", encoding="utf-8") as fh:
        fh.write(text)
    result = {"imitation": before.terms, "learned": after.terms, "initial": dict(zip(rollout.names, rollout.theta0.tolist())),
              "learned_params": values, "rollouts": args.rollouts, "wall_s": wall}
    with open(os.path.join(args.out, "result.json"), "w", encoding="utf-8") as fh:
        json.dump(result, fh, indent=2)
    _plot(path0, path1, before, after, os.path.join(args.out, "salesman_paths.png"),
          f"python -m lab.applications.salesman_study --rollouts {args.rollouts}")
    b, a = before.terms, after.terms
    print(f"imitation: done at {b['time']:.3f} s, jerk {b['jerk']:.4g} rad²/s⁵, closest approach "
          + ", ".join(f"{k} {1e3 * v:.1f} mm" for k, v in zip("abcd", b["via"])))
    print(f"learned:   done at {a['time']:.3f} s ({a['time'] / b['time']:.2f}x), jerk {a['jerk']:.4g} rad²/s⁵ "
          f"({a['jerk'] / b['jerk']:.2f}x), closest approach " + ", ".join(f"{k} {1e3 * v:.1f} mm" for k, v in zip("abcd", a["via"])))
    print(f"{wall:.0f} s wall; wrote {args.out}/salesman_paths.png, salesman_learning.csv, salesman.learned.yaml, result.json")
    return 0


def _plot(path0, path1, before, after, out, command):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 5))
    ax.plot(path0[:, 1], path0[:, 2], lw=1.2, label=f"imitation: {before.terms['time']:.2f} s")
    ax.plot(path1[:, 1], path1[:, 2], lw=1.2, label=f"learned: {after.terms['time']:.2f} s")
    for k, p in POINTS.items():
        ax.plot(p[1], p[2], "ko")
        ax.annotate(k, (p[1], p[2]), textcoords="offset points", xytext=(6, 6))
    ax.set(xlabel="y [m]", ylabel="z [m]", aspect="equal", title="motorized travelling salesman (Fig. 2.3): hand path")
    ax.legend(fontsize=8)
    save_figure(fig, out, command)


if __name__ == "__main__":
    raise SystemExit(main())
