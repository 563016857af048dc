"""Text forms of a skill's graph (Mermaid, DOT) and a networkx graph with a layout.

The pictures themselves (PNG/SVG, matplotlib) are drawn by `motorik graph`
(runtime/cli/graph.py): tasks/ does not depend on matplotlib.
"""
from __future__ import annotations

import re
from typing import Any

import networkx as nx

_ID = re.compile(r"[^A-Za-z0-9_]")


def _id(name: str, prefix: str = "") -> str:
    return prefix + _ID.sub("_", name)


def _esc(text: str) -> str:
    return text.replace('"', "#quot;").replace("|", "#124;")


def _active(h: Any) -> str:
    return ", ".join(h.active) if h.active else "—"


def to_mermaid(skill: Any) -> str:
    """Mermaid text: ``stateDiagram-v2`` for an automaton, ``flowchart`` for a Petri net."""
    g = skill.graph
    lines: list[str] = []
    if g.kind == "automaton":
        lines.append("stateDiagram-v2")
        for m in g.modes.values():
            lines.append(f'    state "{_esc(m.name)}<br/>{_esc(_active(m))}" as {_id(m.name, "m_")}')
        lines.append(f"    [*] --> {_id(g.start, 'm_')}")
        for m in g.modes.values():
            for e in m.exits:
                lines.append(f"    {_id(m.name, 'm_')} --> {_id(e.target, 'm_')}: {_esc(e.guard.text)}")
            if m.on_violation:
                lines.append(f"    {_id(m.name, 'm_')} --> {_id(m.on_violation, 'm_')}: violated")
            if m.final:
                lines.append(f"    {_id(m.name, 'm_')} --> [*]")
    else:
        lines.append("flowchart LR")
        init = dict(zip(g.places, g.initial))
        for p in g.places.values():
            dots = " ●" * init[p.name]
            lines.append(f'    {_id(p.name, "p_")}(("{_esc(p.name)}{dots}<br/>{_esc(_active(p))}"))')
        for t in g.transitions:
            lines.append(f'    {_id(t.name, "t_")}["{_esc(t.name)}: {_esc(t.guard.text)}"]')
            for n, w in t.inputs.items():
                lines.append(f"    {_id(n, 'p_')} -->{'|' + str(w) + '|' if w > 1 else ''} {_id(t.name, 't_')}")
            for n, w in t.outputs.items():
                lines.append(f"    {_id(t.name, 't_')} -->{'|' + str(w) + '|' if w > 1 else ''} {_id(n, 'p_')}")
    return "\n".join(lines) + "\n"


def _dq(text: str) -> str:
    body = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return '"' + body + '"'


def to_dot(skill: Any) -> str:
    """Graphviz DOT text (modes/places as ellipses, transitions as boxes)."""
    g = skill.graph
    out = [f"digraph {_dq(skill.name)} {{", "  rankdir=LR;"]
    if g.kind == "automaton":
        out.append('  __start [shape=point];')
        for m in g.modes.values():
            shape = "doublecircle" if m.final else "ellipse"
            out.append(f"  {_dq(m.name)} [shape={shape}, label={_dq(m.name + chr(10) + _active(m))}];")
        out.append(f"  __start -> {_dq(g.start)};")
        for m in g.modes.values():
            for e in m.exits:
                out.append(f"  {_dq(m.name)} -> {_dq(e.target)} [label={_dq(e.guard.text)}];")
            if m.on_violation:
                out.append(f"  {_dq(m.name)} -> {_dq(m.on_violation)} [label=\"violated\", style=dashed];")
    else:
        init = dict(zip(g.places, g.initial))
        for p in g.places.values():
            label = p.name + (" " + "●" * init[p.name] if init[p.name] else "") + "\n" + _active(p)
            out.append(f"  {_dq('p:' + p.name)} [shape=circle, label={_dq(label)}];")
        for t in g.transitions:
            out.append(f"  {_dq('t:' + t.name)} [shape=box, label={_dq(t.name + chr(10) + t.guard.text)}];")
            for n, w in t.inputs.items():
                out.append(f"  {_dq('p:' + n)} -> {_dq('t:' + t.name)}" + (f" [label={w}]" if w > 1 else "") + ";")
            for n, w in t.outputs.items():
                out.append(f"  {_dq('t:' + t.name)} -> {_dq('p:' + n)}" + (f" [label={w}]" if w > 1 else "") + ";")
    out.append("}")
    return "\n".join(out) + "\n"


def to_networkx(skill: Any) -> nx.DiGraph:
    """Nodes with attribute 'kind' ('mode', 'place', 'transition'), 'label'; edges with 'label'."""
    g = skill.graph
    G = nx.DiGraph()
    if g.kind == "automaton":
        for m in g.modes.values():
            G.add_node(m.name, kind="mode", label=f"{m.name}\n{_active(m)}", final=m.final, start=m.name == g.start)
        for m in g.modes.values():
            edges = [(e.target, e.guard.text) for e in m.exits]
            if m.on_violation:
                edges.append((m.on_violation, "violated"))
            for tgt, label in edges:
                if G.has_edge(m.name, tgt):  # parallel edges share one arrow, labels joined
                    G[m.name][tgt]["label"] += " | " + label
                else:
                    G.add_edge(m.name, tgt, label=label)
    else:
        for p in g.places.values():
            G.add_node("p:" + p.name, kind="place", label=f"{p.name}\n{_active(p)}", final=False, start=False)
        for t in g.transitions:
            guard = "" if t.guard.const is True else "\n" + t.guard.text
            G.add_node("t:" + t.name, kind="transition", label=t.name + guard, final=False, start=False)
            for n in t.inputs:
                G.add_edge("p:" + n, "t:" + t.name, label="")
            for n in t.outputs:
                G.add_edge("t:" + t.name, "p:" + n, label="")
    return G


def layered_layout(G: nx.DiGraph) -> dict[Any, Any]:
    """Left-to-right layers by BFS depth from the roots: keeps sequences readable."""
    try:
        order = list(nx.topological_sort(G))
    except nx.NetworkXUnfeasible:
        order = list(G.nodes)
    roots = [n for n in order if G.in_degree(n) == 0] or order[:1]
    depth: dict[Any, int] = {}
    for r in roots:
        for n, d in nx.single_source_shortest_path_length(G, r).items():
            depth[n] = min(depth.get(n, d), d)
    for n in G.nodes:
        G.nodes[n]["layer"] = depth.get(n, 0)
    return nx.multipartite_layout(G, subset_key="layer")
