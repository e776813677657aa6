"""The package-level import graph of toho_core (and the app as one node): check it, draw it.

    python tools/import_graph.py                      # check only: exit 1 on a cycle or an upward arrow
    python tools/import_graph.py --png docs/import_graph.png

A node is a subpackage or top-level module of ``toho_core`` (``toho_core.motion``,
``toho_core.pipeline``, ...); an arrow A -> B means some module of A imports some module of B
(imports inside functions included, as import-linter counts them). The layers are read from the
``core-layers`` contract in ``.importlinter``, so the picture and the CI contract cannot drift apart;
the app sits above them all. Checked: no cycle between nodes, no arrow from a lower layer to a higher
one, and every node placed in a layer. The picture draws the transitive reduction (an arrow implied
by a chain of others is left out, which keeps it readable); the check uses every arrow.
"""

from __future__ import annotations

import argparse
import configparser
import sys
from pathlib import Path

import grimp
import networkx as nx

ROOT = Path(__file__).resolve().parent.parent
APP = "app"
LAYER_NAMES = ["app", "entry points", "workflows", "stages", "base"]


def core_layers(config: Path = ROOT / ".importlinter") -> list[list[str]]:
    """The ``core-layers`` contract's layers, highest first, each a list of node names."""
    cp = configparser.ConfigParser()
    cp.read(config, encoding="utf-8")
    lines = [ln.strip() for ln in cp["importlinter:contract:core-layers"]["layers"].splitlines() if ln.strip()]
    return [[m.strip() for m in ln.replace("|", ":").split(":") if m.strip()] for ln in lines]


def node_of(module: str) -> str:
    """The graph node a module belongs to: ``toho_core.<first part>``, or the app."""
    parts = module.split(".")
    if parts[0] == APP:
        return APP
    return ".".join(parts[:2]) if len(parts) > 1 else parts[0]


def package_graph() -> nx.DiGraph:
    """Arrows between nodes (self-arrows dropped) from grimp's module graph."""
    sys.path.insert(0, str(ROOT))      # build the graph of this checkout, installed or not
    g = grimp.build_graph("toho_core", APP, cache_dir=None)
    dg = nx.DiGraph()
    for m in g.modules:
        a = node_of(m)
        if a == "toho_core":            # the package __init__ is a façade, not a layer
            continue
        dg.add_node(a)
        for imported in g.find_modules_directly_imported_by(m):
            b = node_of(imported)
            if b not in (a, "toho_core"):
                dg.add_edge(a, b)
    return dg


def check(dg: nx.DiGraph, layers: list[list[str]]) -> list[str]:
    """Problems: cycles, arrows from a lower layer up, nodes in no layer. Empty when all is well."""
    rank = {APP: 0} | {n: i + 1 for i, layer in enumerate(layers) for n in layer}
    problems = [f"cycle among {', '.join(sorted(c))}: arrows "
                + ", ".join(f"{a} -> {b}" for a, b in sorted(dg.subgraph(c).edges))
                for c in nx.strongly_connected_components(dg) if len(c) > 1]
    problems += [f"{n} is in no layer of the core-layers contract (.importlinter)"
                 for n in sorted(dg.nodes) if n not in rank]
    problems += [f"upward arrow: {a} ({LAYER_NAMES[rank[a]]}) -> {b} ({LAYER_NAMES[rank[b]]})"
                 for a, b in sorted(dg.edges) if a in rank and b in rank and rank[b] < rank[a]]
    return problems


def wrong_way(dg: nx.DiGraph, layers: list[list[str]]) -> set[tuple[str, str]]:
    """The arrows drawn red: upward ones, and in each cycle the arrows against its flow (nodes
    ordered by layer, then by out- minus in-degree inside the cycle: a greedy feedback-arc choice)."""
    rank = {APP: 0} | {n: i + 1 for i, layer in enumerate(layers) for n in layer}
    bad = {(a, b) for a, b in dg.edges if a in rank and b in rank and rank[b] < rank[a]}
    for c in nx.strongly_connected_components(dg):
        if len(c) > 1:
            sub = dg.subgraph(c)
            ranked = sorted(c, key=lambda n, sub=sub: (rank.get(n, len(rank)), sub.in_degree(n) - sub.out_degree(n), n))
            order = {n: i for i, n in enumerate(ranked)}
            bad |= {(a, b) for a, b in sub.edges if order[b] < order[a]}
    return bad


def _positions(dg: nx.DiGraph, layers: list[list[str]]) -> tuple[dict, list[tuple[str, float, float]]]:
    """Node positions: one band per layer (highest on top); inside a band, rows by the longest
    chain of arrows within the layer, nodes ordered by their neighbours' mean x (fewer crossings)."""
    bands = [[APP]] + layers
    pos: dict[str, tuple[float, float]] = {}
    spans = []
    y = 0.0
    for band, members in zip(LAYER_NAMES, bands):
        members = [m for m in members if m in dg]
        sub = dg.subgraph(members)
        depth = dict.fromkeys(members, 0)
        if nx.is_directed_acyclic_graph(sub):
            for n in reversed(list(nx.topological_sort(sub))):
                depth[n] = max((depth[s] + 1 for s in sub.successors(n)), default=0)
        rows: dict[int, list[str]] = {}
        for n in members:
            rows.setdefault(max(depth.values(), default=0) - depth[n], []).append(n)
        top = y
        for r in sorted(rows):
            row = sorted(rows[r], key=lambda n: (_mean_x(dg, n, pos), n))
            even = [(i + 0.5) / len(row) for i in range(len(row))]
            # halfway between the even spread and the neighbours' mean x, kept 0.12 apart
            xs = [0.5 * (e + _mean_x(dg, n, pos)) for e, n in zip(even, row)]
            for i in range(1, len(xs)):
                xs[i] = max(xs[i], xs[i - 1] + 0.12)
            shift = max(0.0, xs[-1] - 0.97)
            for n, x in zip(row, xs):
                pos[n] = (max(0.03, x - shift), y)
            y -= 1.0
        spans.append((band, top + 0.45, y + 0.55))
        y -= 0.6
    return pos, spans


def _mean_x(dg: nx.DiGraph, n: str, pos: dict) -> float:
    xs = [pos[m][0] for m in list(dg.predecessors(n)) + list(dg.successors(n)) if m in pos]
    return sum(xs) / len(xs) if xs else 0.5


def draw(dg: nx.DiGraph, layers: list[list[str]], out: Path, problems: list[str]) -> None:
    """A PNG of the layered graph: the transitive reduction of the arrows, and in red every arrow
    that closes a cycle or points up (none, on a tree that passes the check)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch

    bad = wrong_way(dg, layers)
    dag = nx.DiGraph(dg)
    dag.remove_edges_from(bad)
    pos, spans = _positions(dag, layers)
    red = nx.transitive_reduction(dag) if nx.is_directed_acyclic_graph(dag) else dag
    height = -min(y for _, y in pos.values()) + 1.5
    fig, ax = plt.subplots(figsize=(15, 1.1 * height + 1))
    colours = ["#f4d6cc", "#f7e7b4", "#d3e4f4", "#d5efd2", "#e6e0f0"]
    for (band, top, bottom), colour in zip(spans, colours):
        ax.add_patch(plt.Rectangle((-0.06, bottom), 1.12, top - bottom, color=colour, zorder=0))
        ax.text(-0.055, top - 0.08, band, fontsize=13, fontweight="bold", va="top", zorder=1)
    for (a, b), wrong in [(e, False) for e in red.edges] + [(e, True) for e in sorted(bad)]:
        (xa, ya), (xb, yb) = pos[a], pos[b]
        same_row = abs(ya - yb) < 1e-6
        ax.add_patch(FancyArrowPatch((xa, ya), (xb, yb), arrowstyle="-|>", mutation_scale=15 if wrong else 13,
                                     color="#d62728" if wrong else "#555555", lw=2.0 if wrong else 0.9,
                                     alpha=0.9 if wrong else 0.75, shrinkA=16, shrinkB=16,
                                     connectionstyle="arc3,rad=0.25" if same_row or wrong else "arc3,rad=0.04",
                                     zorder=2.5 if wrong else 2))
    for n, (x, y) in pos.items():
        ax.text(x, y, n.removeprefix("toho_core."), ha="center", va="center", fontsize=11, zorder=3,
                bbox={"boxstyle": "round,pad=0.35", "fc": "white", "ec": "#333333", "lw": 1.0})
    ax.set_xlim(-0.07, 1.07)
    ax.set_ylim(min(b for _, _, b in spans) - 0.1, 0.6)
    ax.axis("off")
    ax.set_title("toho_core import graph by subpackage (app: the studio, one node). Arrows point from "
                 "importer to imported, always downward or within a layer;\nan arrow implied by a chain "
                 f"of others is not drawn. {dg.number_of_nodes()} nodes, {dg.number_of_edges()} arrows "
                 f"({red.number_of_edges()} drawn), "
                 + (f"{len(problems)} PROBLEM(S), the red arrows close a cycle or point up" if problems
                    else "no cycles")
                 + ". Layers: .importlinter (core-layers).",
                 fontsize=11)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--png", type=Path, help="write the picture here (e.g. docs/import_graph.png)")
    a = ap.parse_args(argv)
    layers = core_layers()
    dg = package_graph()
    problems = check(dg, layers)
    for p in problems:
        print(p, file=sys.stderr)
    if a.png:
        draw(dg, layers, a.png, problems)
        print(a.png)
    print(f"{dg.number_of_nodes()} nodes, {dg.number_of_edges()} arrows: "
          + ("ok" if not problems else f"{len(problems)} problem(s)"))
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
