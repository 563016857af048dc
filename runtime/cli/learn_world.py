"""`motorik learn SKILL.yaml` for a skill with a ``learning:`` block: learning in its world.

What is learned, the reward and where episodes start come from the skill's ``learning:``
(tasks/learning_spec.py; episodes in runtime/learning/world_episodes.py): its learnables,
the DMP weights of ``learning.weights``, the reward kind (``ball_distance``, ``tumble``,
``tour``). The algorithms, ``--iterations``, ``--rollouts``, ``--sigma``, ``--seed``,
``--workers`` and ``--ray`` are those of `motorik learn`; the reward weights of its flags do
not apply (the skill's reward does).

Written under ``--out DIR``: ``learning_curve.csv``/``.png`` and ``session.pkl`` (the
`LearningSession`), ``<skill>.learned.yaml`` (learnables and DMP weights written into the
source, so it replays on its own; validated by loading it), ``result.json``.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np


def has_learning(path: str) -> bool:
    """Whether the skill file at ``path`` declares ``learning:`` (cheap: the YAML is parsed, not built)."""
    from motorik.tasks.yamlsrc import parse_yaml

    try:
        with open(path, encoding="utf-8") as fh:
            root = parse_yaml(fh.read(), path)
    except (OSError, UnicodeDecodeError):
        return False
    return isinstance(root.v, dict) and "learning" in root.v


def run_world(args, algorithm) -> int:
    from motorik.learners import BoundedSearch, LearningSession
    from motorik.runtime.learning.world_episodes import WorldEpisodes, WorldEpisodesError, WorldRollout, weights_source
    from motorik.tasks import learned_skill_source, loads_skill, relocated_skill_source

    if not (math.isfinite(args.sigma) and args.sigma > 0):
        raise WorldEpisodesError(f"--sigma: expected a positive fraction of the parameter range, got {args.sigma}")
    out = Path(args.out)
    stem = Path(args.skill).stem
    w0 = time.perf_counter()
    rollout = WorldRollout(args.skill, dt=args.dt)
    names, low, high, theta0 = rollout.names, rollout.low, rollout.high, rollout.theta0
    span = high - low
    sigma = args.sigma * np.where(np.isfinite(span), span, np.maximum(np.abs(theta0), 1.0))
    with WorldEpisodes(rollout, workers=args.workers, seed=args.seed, ray=args.ray) as episodes:
        algo = BoundedSearch(algorithm(args.algo, theta0, sigma, args.rollouts, args.seed, args.lr), low, high)
        if not args.quiet:
            print(f"learning {len(names)} parameters of {rollout.skill_name!r} in its world with {args.algo}: "
                  f"{args.iterations} updates x {args.rollouts} rollouts"
                  + (f" on Ray ({args.ray})" if args.ray else f", {args.workers} worker(s)"), flush=True)
        first = rollout.run(theta0)
        session = LearningSession(algo, episodes, directory=out, evaluate=None if args.no_eval else rollout,
                                  command=f"motorik learn {args.skill} --algo {args.algo} --iterations {args.iterations} "
                                          f"--rollouts {args.rollouts} --seed {args.seed}", progress=not args.quiet)
        session.run(args.iterations)
        learned = rollout.clip(session.algorithm.theta)
        last = rollout.run(learned)
    wall = time.perf_counter() - w0
    k = len(rollout.param_names)
    values = dict(zip(rollout.param_names, learned[:k].tolist()))
    text = learned_skill_source(rollout.source, values, rollout.file)
    weights, j = {}, k
    for p, size in rollout.weight_prims:
        weights[p] = learned[j: j + size]
        j += size
    if weights:
        text = weights_source(text, weights, rollout.file)
    # the files it names (scene, meshes, primitives) named from where it is written (issue 23)
    text = relocated_skill_source(text, rollout.base_dir, str(out.resolve()), rollout.file)
    text = (f"# learned by motorik learn --algo {args.algo} ({session.n_updates_done} updates x {args.rollouts} "
            f"rollouts, seed {args.seed}): return {first.ret:.4f} -> {last.ret:.4f}\n" + text)
    yaml_path = out / f"{stem}.learned.yaml"
    loads_skill(text, name=str(yaml_path), base_dir=str(out.resolve()))  # runnable where it is written
    out.mkdir(parents=True, exist_ok=True)
    yaml_path.write_text(text, encoding="utf-8")
    result = {"skill": str(args.skill), "algo": args.algo, "iterations": session.n_updates_done,
              "rollouts": args.rollouts, "seed": args.seed, "names": names, "initial": theta0.tolist(),
              "learned": learned.tolist(), "initial_terms": _plain(first.terms), "learned_terms": _plain(last.terms),
              "initial_return": first.ret, "learned_return": last.ret, "wall_s": wall}
    (out / "result.json").write_text(json.dumps(result, indent=2), encoding="utf-8")
    print(f"initial: return {first.ret:.4f} ({_terms(first.terms)})")
    print(f"learned: return {last.ret:.4f} ({_terms(last.terms)})")
    print(f"{session.rollouts} rollouts in {wall:.1f} s wall; wrote {out / 'learning_curve.csv'}, "
          f"{out / 'learning_curve.png'}, {yaml_path}, {out / 'result.json'}")
    return 0


def _plain(terms: dict) -> dict:
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in terms.items()}


def _terms(terms: dict) -> str:
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in terms.items()
                     if not isinstance(v, (list, tuple)))
