"""`motorik graph SKILL`: draw a skill's task graph and emit Mermaid or DOT text.

``--format mermaid|dot`` prints the text to stdout (or writes it with ``-o x.mmd|x.dot``);
``-o x.png`` / ``-o x.svg`` draws it with matplotlib (default: ``runs/<skill>.png``).
"""
from __future__ import annotations

import argparse
import os
import sys

from motorik.runtime.cli.shipped import skill_path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("skill", metavar="SKILL", type=skill_path, help="skill YAML file or a shipped skill's name")
    parser.add_argument("--format", "-f", choices=("png", "svg", "mermaid", "dot"), default=None,
                        help="output format (default: from -o's extension, else png)")
    parser.add_argument("--output", "-o", default=None,
                        help="output file (default: runs/<skill>.<format> for pictures, stdout for text)")


_EXT = {".png": "png", ".svg": "svg", ".mmd": "mermaid", ".mermaid": "mermaid", ".dot": "dot", ".gv": "dot"}


def draw(skill, path: str, title: str) -> str:
    """Draw the skill's graph to a PNG or SVG file (by extension); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import networkx as nx

    from motorik.tasks.render import layered_layout, to_networkx

    G = to_networkx(skill)
    pos = layered_layout(G)
    layers = max((d["layer"] for _, d in G.nodes(data=True)), default=0)
    fig, ax = plt.subplots(figsize=(max(6.0, 2.4 * (layers + 1)), 4.8))
    kinds = nx.get_node_attributes(G, "kind")
    for kind, shape, color in (("mode", "o", "#cfe2ff"), ("place", "o", "#d1e7dd"), ("transition", "s", "#343a40")):
        nodes = [n for n in G.nodes if kinds[n] == kind]
        nx.draw_networkx_nodes(G, pos, nodelist=nodes, node_shape=shape, node_color=color,
                               node_size=2600 if kind != "transition" else 500, ax=ax,
                               edgecolors=["#dc3545" if G.nodes[n]["final"] else "#495057" for n in nodes],
                               linewidths=[3 if G.nodes[n]["final"] else 1 for n in nodes])
    nx.draw_networkx_labels(G, pos, labels={n: (G.nodes[n]["label"] if kinds[n] != "transition" else "")
                                            for n in G.nodes}, font_size=8, ax=ax)
    nx.draw_networkx_edges(G, pos, ax=ax, arrows=True, node_size=2600, connectionstyle="arc3,rad=0.08")
    elabels = {(u, v): d["label"] for u, v, d in G.edges(data=True) if d["label"]}
    nx.draw_networkx_edge_labels(G, pos, edge_labels=elabels, font_size=7, ax=ax)
    for n in G.nodes:
        if kinds[n] == "transition":  # name and guard under the bar
            ax.annotate(G.nodes[n]["label"], pos[n], xytext=(0, -18), textcoords="offset points",
                        ha="center", va="top", fontsize=7)
    ax.set_title(title, fontsize=9)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    from motorik.tasks import load_skill, to_dot, to_mermaid

    skill = load_skill(args.skill)
    fmt = args.format
    if fmt is None:
        fmt = _EXT.get(os.path.splitext(args.output)[1].lower(), "png") if args.output else "png"
    if fmt in ("mermaid", "dot"):
        text = to_mermaid(skill) if fmt == "mermaid" else to_dot(skill)
        if args.output:
            with open(args.output, "w", encoding="utf-8") as fh:
                fh.write(text)
            print(args.output)
        else:
            sys.stdout.write(text)
        return 0
    out = args.output or os.path.join("runs", f"{skill.name}.{fmt}")
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    cmd = "motorik graph " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 and sys.argv[1] == "graph" else \
        f"motorik graph {args.skill}"
    draw(skill, out, title=f"{skill.name} ({skill.graph.kind})  —  {cmd}")
    print(out)
    return 0
