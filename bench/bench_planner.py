"""Planning time: the lazy product A* of ltl_planner_node.planner against the explicit baseline
that users of automata tools build (the formula's DFA from ltlf2dfa/MONA, its full product with
the graph, networkx Dijkstra), on Voronoi cell graphs of 100, 1,000 and 10,000 cells, for tasks
visiting 1-6 landmarks in order, with and without an avoid clause. Both must find the same cost.

Run by hand: nice -n 10 .venv/bin/python bench/bench_planner.py [--starts 7] [--sizes 100 1000]

Graphs come from osm_map_server's Voronoi builder (landmarks plus seeded random points in a
square of 40 m cells). "ours" is the p50 of plan() over random start cells once the graph's
index is built (the node plans many tasks on one map); "first plan()" is the first call on a
fresh graph, index and landmark distance tables included, and prepare() what the node spends
on them once when a map arrives. The baseline's DFA is compiled once per
formula (its time shown apart, not counted in its p50: generous to the baseline).
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import networkx as nx
import numpy as np

from ltl_planner_node import ltl
from ltl_planner_node.planner import plan, prepare
from osm_map_server.voronoi import build_cell_graph, square_region

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from ltlf_reference import ReferenceFormula  # noqa: E402  (the printer and MONA DFA reader)

CELL_SIZE_M = 40.0
LANDMARKS = [f"at_l{i}" for i in range(6)]
AVOID = "at_x"


def cell_graph(n_cells: int, seed: int) -> nx.Graph:
    """A Voronoi cell graph of n_cells, landmark cells 0-5 (at_l0..at_l5) and 6 (at_x)."""
    half = CELL_SIZE_M * math.sqrt(n_cells) / 2
    rng = np.random.default_rng(seed)
    anchors = rng.uniform(-0.9 * half, 0.9 * half, size=(len(LANDMARKS) + 1, 2))
    graph = build_cell_graph(square_region(half), anchors, n_cells - len(anchors), seed)
    for cell in graph:
        graph.nodes[cell].update(props=frozenset(), landmark=None)
    for cell, prop in enumerate(LANDMARKS + [AVOID]):
        graph.nodes[cell].update(props=frozenset({prop}), landmark=prop[3:].upper())
    return graph


def ordered_visits(k: int, avoid: bool) -> ltl.Formula:
    """F(l0 & F(l1 & ... F l(k-1))), and G !x when avoiding."""
    f: ltl.Formula = LANDMARKS[k - 1]
    for prop in reversed(LANDMARKS[:k - 1]):
        f = ("&", prop, ("F", f))
    f = ("F", f)
    return ("&", f, ("G", ("!", AVOID))) if avoid else f


def baseline_cost(graph: nx.Graph, reference: ReferenceFormula, start: int) -> float:
    """Cheapest accepting path in the explicit product of the graph and the formula's DFA."""
    dfa = reference.dfa
    letters = {label: {reference.atoms[p].upper() for p in label if p in reference.atoms}
               for label in {graph.nodes[c]["props"] for c in graph}}
    step = {}  # (state, label) -> state, as an automata user would tabulate it

    def after(state: int, cell: int) -> int:
        label = graph.nodes[cell]["props"]
        key = (state, label)
        if key not in step:
            step[key] = dfa.step(state, letters[label])
        return step[key]

    first = (start, after(dfa.step(dfa.initial, set()), start))
    product = nx.DiGraph()
    product.add_node(first)
    frontier, seen = [first], {first}
    while frontier:
        cell, state = frontier.pop()
        if state in dfa.accepting:
            product.add_edge((cell, state), "accept", length=0.0)
        for nxt, edge in graph.adj[cell].items():
            node = (nxt, after(state, nxt))
            product.add_edge((cell, state), node, length=edge["length"])
            if node not in seen:
                seen.add(node)
                frontier.append(node)
    return nx.dijkstra_path_length(product, first, "accept", weight="length")


def timed(call):
    began = time.perf_counter()
    value = call()
    return value, (time.perf_counter() - began) * 1000


def run(sizes: list[int], n_starts: int, seed: int) -> None:
    print(f"{'cells':>6} {'lm':>3} {'avoid':>5} | {'ours p50':>9} {'max':>7} {'exp':>5} | "
          f"{'DFA':>7} {'baseline p50':>12} | {'speed-up':>8}  costs")
    rows = []
    for n_cells in sizes:
        graph = cell_graph(n_cells, seed)
        rng = np.random.default_rng(seed + 1)
        starts = [int(c) for c in rng.choice(np.arange(7, n_cells), size=n_starts, replace=False)]
        _, first_ms = timed(lambda: plan(graph, ordered_visits(4, True), starts[0]))
        fresh = graph.copy()
        _, prepare_ms = timed(lambda: prepare(fresh))
        print(f"{n_cells:>6} cells, {graph.number_of_edges()} edges: first plan() on the graph "
              f"{first_ms:.1f} ms (index and landmark distances built); prepare() "
              f"{prepare_ms:.1f} ms")
        prepare(graph)  # as the node does on a new map
        for k in range(1, len(LANDMARKS) + 1):
            for avoid in (False, True):
                task = ordered_visits(k, avoid)
                ours = [timed(lambda s=s: plan(graph, task, s)) for s in starts]
                reference, dfa_ms = timed(lambda: ReferenceFormula(task))
                theirs = [timed(lambda s=s: baseline_cost(graph, reference, s))
                          for s in starts[:max(1, n_starts if n_cells <= 1000 else 3)]]
                agree = all(math.isclose(p.cost, cost, rel_tol=1e-9)
                            for (p, _), (cost, _) in zip(ours, theirs))
                p50 = statistics.median(ms for _, ms in ours)
                base = statistics.median(ms for _, ms in theirs)
                rows.append((n_cells, k, avoid, p50, base))
                print(f"{n_cells:>6} {k:>3} {'yes' if avoid else 'no':>5} | {p50:>7.2f}ms "
                      f"{max(ms for _, ms in ours):>5.1f}ms {ours[0][0].expansions:>5} | "
                      f"{dfa_ms:>5.0f}ms {base:>10.1f}ms | {base / p50:>7.0f}x  "
                      f"{'same' if agree else 'DIFFER'}", flush=True)
    slowest = min(base / p50 for *_, p50, base in rows)
    print(f"smallest speed-up over the baseline: {slowest:.0f}x")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10000])
    parser.add_argument("--starts", type=int, default=7, help="start cells per row")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    run(args.sizes, args.starts, args.seed)
