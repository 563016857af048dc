"""`motorik learn SKILL.yaml --algo power|enac|pibb`: learn a skill's switch phases (and DMP weights).

Reinforcement learning of the phases at which the task graph switches (proposal 2.3.1.2,
Fig. 2.3, the motorized travelling salesman): the parameter vector is the skill's
``learnable:`` parameters in declaration order (plus the DMP weights of ``--weights PRIM``
primitives), each episode runs the skill in fast mode on its robot (`SkillEpisodes`), and
a `LearningSession` runs ``ask``/``evaluate``/``tell`` for ``--iterations`` updates of
``--rollouts`` episodes each, saving every update.

Written under ``--out DIR``: ``learning_curve.csv`` and ``learning_curve.png`` (the start
first, then per update the noise-free mean's return unless ``--no-eval``, and the mean over
the rollouts), ``session.pkl`` (a second call with the same DIR and the same algorithm
options resumes; another ``--algo``, ``--lr``, ``--sigma``, ``--rollouts`` or ``--seed`` is
refused with the differences named), ``<skill>.learned.yaml`` (the source with the
learnable ``init:`` values replaced by the learned ones, validated by loading it),
``<skill>.learned_weights.npz`` when weights were learned, and ``result.json`` (names,
initial and learned parameters, their returns and reward terms). The learned YAML runs where
it is written: the files it names (``file:`` and ``library:`` primitives, demonstrations, its
scene) are named relative to ``--out`` (`motorik.tasks.relocated_skill_source`).

The default reward (`SkillReward`) covers the whole goal of every top-priority primitive:
joints, frame positions, orientations (the goal chart's angle) and poses (both), at their
closest approach and where the episode ends. ``--explain`` prints its terms for the skill
(their weights, what they measure, which primitives they cover) and the terms of the initial
episode, then exits without learning (no ``--out`` needed).

The learned parameters are the best *evaluated* ones -- the start, the noise-free mean after
an update, or a single rollout (episodes are deterministic) -- not the learner's final mean,
which can be worse than the start; the output says which it wrote (``learned_source`` in
result.json) and what the final mean returned. ``--rollouts`` is what runs: ``enac`` and
``pibb`` need at least 2 per update and refuse fewer.

The parameter vector the learners see (the "policy" of a skill: episodic exploration in
parameter space) is, in this order, the skill's ``learnable:`` values in declaration order,
then the DMP weights of each ``--weights PRIM`` (``theta[d * n_basis + j]``, in the units of
the primitive's space); see learners/GUIDE.md for the learners' interfaces.

A skill with a ``learning:`` block is learned in its world instead (runtime/cli/learn_world.py:
its own reward, DMP weights and start posture). ``--ray local|ADDRESS`` runs the episodes on
Ray (``motorik[distributed]``).

Exploration: std dev ``--sigma`` x (high - low) per bounded parameter (x max(|init|, 1)
for an unbounded one); the learner's mean is projected onto the bounds after every update
(`BoundedSearch`). Algorithms: ``power`` = `RewardWeightedEM` with importance sampling
over the ``--rollouts`` best episodes so far and adapted sigma (PoWER, Kober & Peters);
``enac`` = `EpisodicPolicyGradient` (episodic Natural Actor-Critic, fixed-KL step
``--lr``); ``pibb`` = `PIBB` (covariance decay 0.9 per update).

Exit status 0; 2 for bad input (one ``motorik: ...`` line).
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from motorik.learners.algorithms import MIN_SAMPLES as MIN_ROLLOUTS
from motorik.learners.algorithms import NAMES as ALGOS  # the one registry: power, enac, pibb
from motorik.runtime.cli.shipped import skill_path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("skill", metavar="SKILL.yaml", type=skill_path,
                   help="skill file with a learnable: block (or a shipped skill's name)")
    p.add_argument("--algo", choices=ALGOS, default="power", help="learner (default power)")
    p.add_argument("--iterations", type=int, default=10, metavar="N", help="updates (default 10)")
    p.add_argument("--rollouts", type=int, default=8, metavar="K", help="episodes per update (default 8)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the learner's exploration (default 0)")
    p.add_argument("--out", metavar="DIR", help="output directory (resumes a session found there); required unless --explain")
    p.add_argument("--explain", action="store_true",
                   help="print the reward's terms for this skill and the initial episode's, then exit without learning")
    p.add_argument("--workers", type=int, default=1, help="worker processes for the episodes (default 1)")
    p.add_argument("--sigma", type=float, default=0.1,
                   help="exploration std dev as a fraction of each parameter's range (default 0.1)")
    p.add_argument("--lr", type=float, default=1.0, help="enac: step (KL step of the Fisher metric, default 1.0)")
    p.add_argument("--weights", action="append", default=[], metavar="PRIM",
                   help="also learn this primitive's DMP weights (repeatable)")
    p.add_argument("--max-duration", type=float, default=20.0, help="episode time limit [s] (default 20)")
    p.add_argument("--dt", type=float, default=1e-3, help="tick period [s]")
    p.add_argument("--no-eval", action="store_true", help="do not run the noise-free mean after each update")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="run the episodes on Ray: 'local' (a private instance on 127.0.0.1) or a cluster address "
                        "(pip install 'motorik[distributed]'); the same per-rollout seeds give the same results")
    p.add_argument("--w-end", type=float, default=None,
                   help="reward weight of the goals missed at the end [1/m² or 1/rad²] (default: as --w-via)")
    for name, default, unit in (("w-time", 1.0, "1/s"), ("w-via", 1000.0, "1/m² or 1/rad²"),
                                ("w-error", 100.0, "1/(m² s)"), ("w-acc", 1e-3, "s³/rad²"), ("w-torque", 0.0, "1/(N² m² s)"),
                                ("fault-penalty", 100.0, ""), ("unfinished-penalty", 50.0, "")):
        p.add_argument(f"--{name}", type=float, default=default, help=f"reward weight [{unit}] (default {default:g})"
                       if unit else f"reward term (default {default:g})")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _error(msg: str, **where):
    from motorik.runtime.learning.skill_episodes import SkillEpisodesError

    return SkillEpisodesError(msg, **where)


def _algorithm(name: str, theta0, sigma, K: int, seed: int, lr: float):
    """The learner by name (the one registry: `motorik.learners.make_algorithm`)."""
    from motorik.learners import make_algorithm

    return make_algorithm(name, theta0, sigma, n_samples=K, seed=seed, learning_rate=lr)


def _fmt(names, values) -> str:
    return ", ".join(f"{n}={v:.4f}" for n, v in zip(names, values))


def run(args) -> int:
    from .learn_world import has_learning, run_world

    world = has_learning(args.skill)
    if args.explain:
        return _explain_world(args) if world else _explain(args)
    if args.out is None:
        raise _error("--out: the output directory is required (or --explain to see the reward without learning)",
                     field="--out", expected="a directory")
    if world:  # the skill says what to learn and how to score it, in its world
        return run_world(args, _algorithm)
    return _run_skill(args)


def _reward(args):
    from motorik.runtime.learning.skill_episodes import SkillReward

    return SkillReward(w_time=args.w_time, w_via=args.w_via, w_end=args.w_end, w_error=args.w_error, w_acc=args.w_acc,
                       w_torque=args.w_torque, fault_penalty=args.fault_penalty,
                       unfinished_penalty=args.unfinished_penalty)


def _explain(args) -> int:
    """``--explain``: the reward's terms for this skill and the initial episode's, no learning."""
    from motorik.runtime.learning.skill_episodes import SkillRollout

    reward = _reward(args)
    ro = SkillRollout(args.skill, primitives=args.weights, reward=reward, max_duration=args.max_duration, dt=args.dt)
    print(reward.explain(ro, ro.run(ro.theta0)))
    return 0


def _explain_world(args) -> int:
    """``--explain`` of a skill learned in its world: its ``learning:`` block's reward, and the
    initial episode's terms (runtime/learning/world_episodes.py)."""
    from motorik.runtime.learning.world_episodes import WorldRollout

    rollout = WorldRollout(args.skill, dt=args.dt)
    first = rollout.run(rollout.theta0)
    spec = getattr(rollout, "spec", None)
    reward = getattr(spec, "reward", None)
    print(f"reward of skill '{rollout.skill_name}' in its world (its learning: block; tasks/FORMAT.md, "
          f"'Learning in the world'): {reward if reward is not None else ''}".rstrip())
    print(f"initial episode: return {first.ret:.6g}")
    for k, v in first.terms.items():
        print(f"  {k:<16} {v}")
    return 0


def _run_skill(args) -> int:
    from motorik.learners import BoundedSearch, LearningSession
    from motorik.runtime.learning.skill_episodes import SkillEpisodes
    from motorik.tasks import learned_skill_source, loads_skill, relocated_skill_source

    for field, v, lo in (("--iterations", args.iterations, 1), ("--rollouts", args.rollouts, 1), ("--workers", args.workers, 1)):
        if v < lo:
            raise _error(f"{field}: expected an integer >= {lo}, got {v}", field=field, value=v, expected=f">= {lo}")
    need = MIN_ROLLOUTS[args.algo]
    if args.rollouts < need:
        raise _error(f"--rollouts: --algo {args.algo} needs at least {need} rollouts per update (it "
                     f"{'regresses the returns on the sampled perturbations' if args.algo == 'enac' else 'weights samples against each other'}), "
                     f"got {args.rollouts}; use --algo power for one rollout per update",
                     field="--rollouts", value=args.rollouts, expected=f">= {need} for --algo {args.algo}")
    if not (math.isfinite(args.sigma) and args.sigma > 0):
        raise _error(f"--sigma: expected a positive fraction of the parameter range, got {args.sigma}")
    reward = _reward(args)
    out = Path(args.out)
    stem = Path(args.skill).stem
    w0 = time.perf_counter()
    with SkillEpisodes(args.skill, primitives=args.weights, reward=reward, max_duration=args.max_duration,
                       dt=args.dt, workers=args.workers, seed=args.seed) as episodes:
        ro = episodes.rollout
        if args.ray:  # the same episodes, run as Ray tasks (same per-rollout seeds as serial and the pool)
            from motorik.learners.ray_episodes import RayEpisodes

            episodes.close()
            episodes._inner = RayEpisodes(ro, returns_only=True, seed=args.seed, address=args.ray)
        names, low, high, theta0 = ro.names, ro.low, ro.high, ro.theta0
        span = high - low
        scale = np.where(np.isfinite(span), span, np.maximum(np.abs(theta0), 1.0))
        sigma = args.sigma * scale
        algo = BoundedSearch(_algorithm(args.algo, theta0, sigma, args.rollouts, args.seed, args.lr), low, high)
        if not args.quiet:
            print(f"learning {len(names)} parameters of {ro.skill_name!r} on {ro.robot_name} with {args.algo}: "
                  f"{args.iterations} updates x {args.rollouts} rollouts, {args.workers} worker(s)", flush=True)
        first = ro.run(theta0)
        # a session saved by another algorithm (another --algo, --lr, --sigma, --rollouts, --seed) is refused
        # with the differences named: it is never silently continued
        session = LearningSession(algo, episodes, directory=out, evaluate=None if args.no_eval else ro,
                                  command=f"motorik learn {args.skill} --algo {args.algo} --iterations {args.iterations} "
                                          f"--rollouts {args.rollouts} --seed {args.seed}",
                                  progress=not args.quiet, start_return=first.ret)
        resumed = session.n_updates_done
        if resumed and not args.quiet:
            print(f"resuming {out}: {resumed} updates already done", flush=True)
        session.run(args.iterations)
        # the learned parameters are the best *evaluated* ones: the start, a noise-free mean after an update,
        # or a rollout (episodes are deterministic, so a rollout's return is exact) -- never an untested
        # final mean that may be worse than where it started
        best = session.best()
        learned = ro.clip(best["theta"])
        last = ro.run(learned)
        final_mean = ro.clip(session.algorithm.theta)
        final_ret = session.rows[-1][3] if not args.no_eval and session.rows else ro.run(final_mean).ret
    wall = time.perf_counter() - w0
    k = len(ro.param_names)
    values = dict(zip(ro.param_names, learned[:k].tolist()))
    header = (f"# learned by motorik learn --algo {args.algo} ({session.n_updates_done} updates x {args.rollouts} "
              f"rollouts, seed {args.seed}): return {first.ret:.4f} -> {last.ret:.4f}, the best evaluated parameters "
              f"({best['source']}; the learner's final mean returned {final_ret:.4f})\n")
    # the files it names (file:/library: primitives, demonstrations, a scene) named from where it is written
    body = relocated_skill_source(learned_skill_source(ro.source, values, ro.file), ro.base_dir, str(out.resolve()), ro.file)
    text = header + body
    yaml_path = out / f"{stem}.learned.yaml"
    check = loads_skill(text, name=str(yaml_path), base_dir=str(out.resolve()))  # runnable where it is written
    for n, v in values.items():
        if abs(check.parameters[n] - v) > 1e-12 * max(1.0, abs(v)):
            raise _error(f"{yaml_path}: learnable '{n}' reads back as {check.parameters[n]}, expected {v}")
    out.mkdir(parents=True, exist_ok=True)
    yaml_path.write_text(text, encoding="utf-8")
    files = [out / "learning_curve.csv", out / "learning_curve.png", yaml_path]
    if ro.weight_prims:
        wpath = out / f"{stem}.learned_weights.npz"
        j = k
        arrays = {}
        for p, size in ro.weight_prims:
            arrays[p] = learned[j: j + size]
            j += size
        np.savez(wpath, **arrays)
        files.append(wpath)

    def terms(r):
        return {"return": r.ret, "t_done": r.t_done, "done": r.done, "fault": r.fault, "via_sq": r.via_sq,
                "end_sq": r.end_sq, "error_sq": r.error_sq, "acc_sq": r.acc_sq, "torque_sq": r.torque_sq,
                "goals": r.goals, "end": r.end}

    result = {"skill": str(args.skill), "algo": args.algo, "iterations": session.n_updates_done, "rollouts": args.rollouts,
              "seed": args.seed, "workers": args.workers, "names": names, "low": low.tolist(), "high": high.tolist(),
              "initial": theta0.tolist(), "learned": learned.tolist(), "learned_source": best["source"],
              "final_mean": final_mean.tolist(), "final_mean_return": final_ret, "initial_terms": terms(first),
              "learned_terms": terms(last), "reward": reward.__dict__, "wall_s": wall}
    (out / "result.json").write_text(json.dumps(result, indent=2), encoding="utf-8")
    files.append(out / "result.json")
    show = names if len(names) <= 12 else ro.param_names  # weights are many: show the switch phases
    n_show = len(show)
    print(f"initial: {_fmt(show, theta0[:n_show])}  return {first.ret:.4f} (done at {first.t_done:.3f} s"
          f"{', FAULT ' + first.fault if first.fault else ''})")
    print(f"learned: {_fmt(show, learned[:n_show])}  return {last.ret:.4f} (done at {last.t_done:.3f} s"
          f"{', FAULT ' + last.fault if last.fault else ''}) -- the best evaluated parameters: {best['source']}"
          f"{'' if best['source'].startswith('mean after update ' + str(session.n_updates_done)) else f'; the final mean returned {final_ret:.4f}'}")
    for name, parts in last.goals.items():  # the goal accuracy the reward reports, start -> learned
        before = first.goals.get(name, {})
        print(f"  goal of {name} (closest): " + ", ".join(
            f"{k} {before.get(k, float('nan')):.4g} -> {v:.4g} {'m' if k == 'distance' else 'rad'}" for k, v in parts.items()))
    print(f"{session.rollouts} rollouts in {wall:.1f} s wall; wrote " + ", ".join(str(f) for f in files))
    return 0
