"""Structural analysis of a built skill's graph (networkx), every finding located: `analyse(skill)`.

A pure function of a built `Skill`; `check.check` runs it on files and text through the loader.

Automaton: modes unreachable from the start, reachable non-final modes without exits
(the skill would stop there for ever), modes from which no final mode is reachable, edges
that can never fire (constant-false guard, or shadowed by an earlier unconditional edge).

Petri net: the reachability graph of the bounded net, built with guards ignored (every
token-enabled transition may fire; the runtime's steps fire transitions one after another
within a tick, so every marking it can reach is in this graph). From it: deadlocks
(reachable non-final markings with no enabled transition), unbounded places (Karp–Miller
test: a marking that strictly covers one of its ancestors), dead transitions (never
enabled), places never marked, final markings never reached.

The exploration is bounded (`limits.PETRI_MARKINGS` markings, `limits.PETRI_FIRINGS`
enabling tests and covering comparisons). A net larger than that is not refused: a warning
says where the analysis stopped, and every finding that needs the whole graph (deadlock,
dead transition, place never marked, final marking unreachable) is drawn only from the
markings that were fully expanded; the frontier left unexpanded is never called a deadlock.

Primitives: never active anywhere; discrete primitives whose goal nothing sets; two
primitives that are active together at the same priority over the same space (they are
superimposed, so neither tracks its own goal: "done" by phase says nothing about where
the robot is); rhythmic primitives that cannot move (zero forcing weights or amplitude).
Learnable parameters that nothing uses.
"""
from __future__ import annotations

from collections import deque
from typing import Any

import networkx as nx
import numpy as np

from . import input_limits as limits
from .errors import Loc, Problem

MAX_MARKINGS = limits.PETRI_MARKINGS  # the old name, kept for callers
MAX_DEADLOCKS_LISTED = 10  # one error each; the rest are counted in one more


def _err(msg: str, loc: Loc | None) -> Problem:
    return Problem("error", msg, loc)


def _warn(msg: str, loc: Loc | None) -> Problem:
    return Problem("warning", msg, loc)


def mode_graph(graph: Any) -> nx.DiGraph:
    """The automaton as a networkx DiGraph (nodes: modes; edge attribute 'edges': list of Edge)."""
    G = nx.DiGraph()
    for m in graph.modes.values():
        G.add_node(m.name, final=m.final)
    for m in graph.modes.values():
        targets = []
        for e in m.exits:
            if e.guard.const is not None and not e.guard.const:
                continue  # never fires
            targets.append((e.target, e))
            if e.guard.const is not None:
                break  # unconditional: the later edges are shadowed
        if m.on_violation is not None:
            targets.append((m.on_violation, None))
        for t, e in targets:
            if G.has_edge(m.name, t):
                G[m.name][t]["edges"].append(e)
            else:
                G.add_edge(m.name, t, edges=[e])
    return G


def _automaton(skill: Any) -> list[Problem]:
    g = skill.graph
    out: list[Problem] = []
    G = mode_graph(g)
    reach = nx.descendants(G, g.start) | {g.start}
    finals = {m.name for m in g.modes.values() if m.final}
    can_finish = set(finals)
    for f in finals:
        can_finish |= nx.ancestors(G, f)
    for m in g.modes.values():
        if m.name not in reach:
            out.append(_warn(f"mode '{m.name}' is unreachable from the start mode '{g.start}'", m.loc))
        if not m.final and not m.exits and m.on_violation is None:
            sev = _err if m.name in reach else _warn
            out.append(sev(f"mode '{m.name}' has no exits and is not final: the skill would stop there", m.loc))
        elif m.name in reach and m.name not in can_finish:
            out.append(_warn(f"no final mode is reachable from mode '{m.name}'", m.loc))
        unconditional = None
        for e in m.exits:
            if unconditional is not None:
                out.append(_warn(f"edge {m.name} -> {e.target} can never fire: the earlier edge "
                                 f"{m.name} -> {unconditional.target} is unconditional", e.loc))
            elif e.guard.const is False or (e.guard.const is not None and not e.guard.const):
                out.append(_warn(f"edge {m.name} -> {e.target} can never fire: its guard is always false", e.loc))
            elif e.guard.const is not None and e.guard.const:
                unconditional = e
    if g.start not in can_finish:
        out.append(_err(f"no final mode is reachable from the start mode '{g.start}'", g.modes[g.start].loc))
    return out


def reachability(net: Any, limit: int | None = None, work: int | None = None
                 ) -> tuple[nx.DiGraph, set[int], bool]:
    """Reachability graph of a Petri net with guards ignored.

    `limit` caps the markings (default `limits.PETRI_MARKINGS`), `work` the enabling tests
    plus covering comparisons (default `limits.PETRI_FIRINGS`).

    Only the transitions with an input place marked (and those without inputs) are tested
    at a marking, and a marking is compared only with the ancestors that hold fewer tokens
    (a strict covering has more tokens in all): a 2000-place chain was N^3 place
    comparisons (23 s, over the checker's time limit; issue 24) and is now N tests.

    Returns
    -------
    G : nx.DiGraph
        Nodes are marking tuples (attribute 'parent': the marking it was first reached
        from, None for the initial one, and 'via': that transition's name: `path`;
        attribute 'expanded': True when its successors were all computed — only False on
        the frontier of an incomplete exploration or an unbounded branch); edges carry the
        transition name as 'label'.
    unbounded : set of int
        Indices of places shown unbounded (a marking strictly covering an ancestor).
    complete : bool
        False when the exploration stopped at a limit before exhausting the graph.
    """
    limit = limits.PETRI_MARKINGS if limit is None else limit
    budget = limits.PETRI_FIRINGS if work is None else work
    G = nx.DiGraph()
    m0 = net.initial
    G.add_node(m0, parent=None, via="")
    parent: dict[tuple, tuple | None] = {m0: None}
    # the fewest tokens on the path from the initial marking to each marking (itself included)
    fewest: dict[tuple, int] = {m0: sum(m0)}
    queue = deque([m0])
    unbounded: set[int] = set()
    complete = True
    fallbacks = [p for p in net._plist if p._fb >= 0]
    live = [tr for tr in net.transitions if tr.guard.const is None or tr.guard.const]
    by_input: list[list] = [[] for _ in net._plist]  # place index -> transitions consuming from it
    sources = []  # transitions without inputs: enabled by any marking (capacities aside)
    for tr in live:
        if tr._in:
            for i, _ in tr._in:
                by_input[i].append(tr)
        else:
            sources.append(tr)
    order = {id(tr): k for k, tr in enumerate(net.transitions)}
    while queue:
        m = queue.popleft()
        seen: dict[int, Any] = {id(tr): tr for tr in sources}
        for i, k in enumerate(m):
            if k:
                for tr in by_input[i]:
                    seen[id(tr)] = tr
        candidates = sorted(seen.values(), key=lambda tr: order[id(tr)])  # declaration order, as before
        budget -= len(candidates) + 1
        if budget < 0:
            complete = False
            break
        G.nodes[m]["expanded"] = True
        moves = []
        for tr in candidates:
            if not net.enabled(m, tr):
                continue
            nm = list(m)
            for i, w in tr._in:
                nm[i] -= w
            for i, w in tr._out:
                nm[i] += w
            moves.append((tuple(nm), tr.name))
        for p in fallbacks:  # a violated place invariant moves its tokens to the fallback
            if m[p._i]:
                nm = list(m)
                nm[p._fb] += nm[p._i]
                nm[p._i] = 0
                moves.append((tuple(nm), p.name + ".violated"))
        for nt, label in moves:
            G.add_edge(m, nt, label=label)
            if nt in parent:
                continue
            # Karp-Miller: strictly covering an ancestor means the difference can be pumped;
            # a covering ancestor has strictly fewer tokens, so none can when none has
            total = sum(nt)
            pumped = False
            a = m if fewest[m] < total else None
            while a is not None:
                budget -= 1
                # a place with a capacity behaves like one with a complement place: it must
                # be equal, not larger, for the covering to be pumpable
                if sum(a) < total and all(x >= y if c is None else x == y for x, y, c in zip(nt, a, net._cap)):
                    unbounded |= {i for i, (x, y) in enumerate(zip(nt, a)) if x > y}
                    pumped = True
                    break
                a = parent[a]
                if a is not None and fewest[a] >= total:
                    break  # no ancestor further up holds fewer tokens
            parent[nt] = m
            fewest[nt] = min(fewest[m], total)
            G.add_node(nt, parent=m, via=label)
            if pumped:
                continue  # do not explore an unbounded branch further
            if len(parent) >= limit:
                complete = False
                G.nodes[m]["expanded"] = False  # its remaining moves were not computed
                queue.clear()
                break
            queue.append(nt)
    return G, unbounded, complete


def path(G: nx.DiGraph, m) -> tuple[str, ...]:
    """The transitions from the initial marking to `m` in the graph of `reachability`."""
    out = []
    while G.nodes[m].get("parent") is not None:
        out.append(G.nodes[m]["via"])
        m = G.nodes[m]["parent"]
    return tuple(reversed(out))


def _petri(skill: Any, G=None) -> list[Problem]:
    net = skill.graph
    out: list[Problem] = []
    G, unbounded, complete = reachability(net) if G is None else G
    plist = net._plist
    expanded = [m for m, done in G.nodes(data="expanded") if done]
    for i in sorted(unbounded):
        p = plist[i]
        out.append(_err(f"place '{p.name}' is unbounded: its tokens can grow without limit "
                        "(give it a capacity or consume what the transitions produce)", p.loc))
    if not complete:
        out.append(_warn(f"the reachability analysis stopped after expanding {len(expanded)} of the {len(G)} markings "
                         f"it found ({limits.named('PETRI_MARKINGS')}, {limits.named('PETRI_FIRINGS')} tests): "
                         "deadlocks were looked for only among the expanded markings; dead transitions, places "
                         "never marked and the reachability of a final marking were not checked", plist[0].loc))
    finals = net.finals
    enabled_somewhere: set[str] = set()
    marked_somewhere: set[int] = set()
    for m in G.nodes:
        marked_somewhere |= {i for i, k in enumerate(m) if k}
    for _, _, d in G.edges(data=True):
        enabled_somewhere.add(d["label"])
    if not unbounded:
        # an unexpanded marking on the frontier has no known successors yet: never a deadlock
        dead = [m for m in expanded if G.out_degree(m) == 0 and m not in finals]
        for m in dead[:MAX_DEADLOCKS_LISTED]:
            via = " -> ".join(path(G, m)) or "the initial marking"
            out.append(_err(f"deadlock: marking {net.marking_label(m)} (after {via}) enables no transition "
                            "and is not final", plist[next((i for i, k in enumerate(m) if k), 0)].loc))
        if len(dead) > MAX_DEADLOCKS_LISTED:
            out.append(_err(f"... and {len(dead) - MAX_DEADLOCKS_LISTED} more deadlocked markings (the first "
                            f"{MAX_DEADLOCKS_LISTED}, in breadth-first order, are listed)", plist[0].loc))
    for tr in net.transitions:
        if tr.guard.const is not None and not tr.guard.const:
            out.append(_warn(f"transition '{tr.name}' can never fire: its guard is always false", tr.loc))
        elif tr.name not in enabled_somewhere and complete and not unbounded:
            out.append(_warn(f"transition '{tr.name}' is dead: no reachable marking enables it", tr.loc))
    if complete and not unbounded:
        for i, p in enumerate(plist):
            if i not in marked_somewhere:
                out.append(_warn(f"place '{p.name}' is never marked (unreachable)", p.loc))
        reached = [f for f in finals if f in G]
        if not reached:
            out.append(_err("no final marking is reachable from the initial marking", plist[0].loc))
        else:
            can_finish = set(reached)
            for f in reached:
                can_finish |= nx.ancestors(G, f)
            for m in G.nodes:
                if m not in can_finish and G.out_degree(m) > 0:
                    out.append(_warn(f"no final marking is reachable from marking {net.marking_label(m)}",
                                     plist[next((i for i, k in enumerate(m) if k), 0)].loc))
                    break
    return out


def _primitives(skill: Any) -> list[Problem]:
    out: list[Problem] = []
    g = skill.graph
    holders = g.modes.values() if g.kind == "automaton" else g.places.values()
    used = {p for h in holders for p in h.active}
    for name, spec in skill.primitives.items():
        if name not in used:
            out.append(_warn(f"primitive '{name}' is never active (no mode/place lists it)", spec.loc))
        elif spec.kind == "discrete" and not spec.goal_set:
            out.append(_warn(f"primitive '{name}' has no goal and no reset sets its 'g': it would move to zeros",
                             spec.loc))
        elif spec.kind == "rhythmic" and (not np.any(spec.dmp.theta) or not np.any(spec.dmp.amplitude)):
            why = "zero forcing weights" if not np.any(spec.dmp.theta) else "amplitude 0"
            out.append(_warn(f"rhythmic primitive '{name}' has {why}: it holds still at its anchor; give it a "
                             "shape (shape: sine or figure_eight with an amplitude, or {demo: file.csv}) or weights",
                             spec.loc))
    return out


def _overlap(a: Any, b: Any) -> str | None:
    """What two primitive spaces both drive ("frame 'x' position", "joints [1, 2]"), or None."""
    ja, jb = getattr(a, "indices", None), getattr(b, "indices", None)
    if ja is not None and jb is not None:
        common = sorted(set(ja) & set(jb))
        return f"joint{'s' if len(common) > 1 else ''} {common}" if common else None
    if ja is None and jb is None and a.frame == b.frame:
        parts = [w for w, x, y in (("position", a.position, b.position), ("orientation", a.orientation, b.orientation))
                 if x and y]
        return f"frame '{a.frame}' {' and '.join(parts)}" if parts else None
    return None


def _superposed(skill: Any, active_sets: list[tuple[tuple[str, ...], str]]) -> list[Problem]:
    """Primitives active together at one priority that drive the same coordinates.

    The Gauss stack solves one priority level as a weighted least-squares compromise, so two
    attractors to different goals in the same space meet in between and neither reaches its
    own; their phases still run to 1 and "done" by phase fires all the same. Warn once per
    pair (legal: superposition with weights is a feature, but it must be meant)."""
    out: list[Problem] = []
    seen: set[tuple[str, str]] = set()
    prims = skill.primitives
    for active, where in active_sets:
        names = [n for n in active if n in prims]
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                pa, pb = prims[a], prims[b]
                key = (min(a, b), max(a, b))
                if pa.priority != pb.priority or key in seen:
                    continue
                common = _overlap(pa.space, pb.space)
                if common is None:
                    continue
                seen.add(key)
                out.append(_warn(f"primitives '{a}' and '{b}' are active together in {where} at the same priority "
                                 f"{pa.priority} and both drive {common}: they are superimposed (weights "
                                 f"{pa.weight:g} and {pb.weight:g}), so neither reaches its own goal while both are "
                                 "active; give one a lower priority (a larger number) or separate their spaces",
                                 pb.loc))
    return out


def _active_sets(skill: Any, G=None) -> list[tuple[tuple[str, ...], str]]:
    g = skill.graph
    if g.kind == "automaton":
        return [(m.active, f"mode '{m.name}'") for m in g.modes.values()]
    marks = list(G[0].nodes) if G is not None else [g.initial]
    return [(g.active_of(m), f"marking {g.marking_label(m)}") for m in marks]


def _parameters(skill: Any) -> list[Problem]:
    env = skill._env
    return [_warn(f"learnable '{n}' is declared but no guard or reset uses it", i["loc"])
            for n, i in env.param_info.items() if n not in env.params_used]


def analyse(skill: Any) -> list[Problem]:
    """Structural problems of a built skill (errors and warnings, each located)."""
    g = skill.graph
    G = reachability(g) if g.kind == "petri" else None
    probs = _automaton(skill) if g.kind == "automaton" else _petri(skill, G)
    return probs + _primitives(skill) + _superposed(skill, _active_sets(skill, G)) + _parameters(skill)
