"""Planning every mission pattern: the 15 pattern families of the Lang2LTL set (its ltl_formula
column; the utterances are never read) and the 4 robotic-mission families it lacks (fair visit,
sequenced / ordered / strictly ordered patrolling), over 1-5 Helsinki landmarks (the restricted
avoidances: one landmark, 1-5 visits) from 5 starts each: how many plan, how many are proven
unsatisfiable (with the reason), how many are refused (size, budget); p95 and max planning time,
wall-clock and this process's CPU time (on a shared machine the wall-clock figures include
waiting for a core).
Then a lasso for G F a & G F b & G !c on a 5,000-cell map.

Run by hand: nice -n 10 .venv/bin/python bench/bench_patterns.py [--starts 5] [--seed 0]
"""
from __future__ import annotations

import argparse
import collections
import random
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from ltl_planner_node import ltl
from ltl_planner_node.planner import PlanningError, plan, prepare
from osm_map_server.environment import load_environment

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from bench_planner import cell_graph, LANDMARKS, AVOID  # noqa: E402
from lang2ltl_patterns import PLACEHOLDERS, extra_patterns, file_patterns  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "lang2ltl-symbolic"
# What a PlanningError says when the task has no plan (proven), as opposed to a refusal.
PROVEN = ("unsatisfiable", "no trace", "no infinite trace", "no path in the map", "no lasso in",
          "never reachable", "not reachable", "which the task avoids")


def patterns() -> dict[tuple[str, int], tuple[str, str]]:
    """(family, count) -> (prefix formula, "file" or "added")."""
    found = {key: (text, "file") for key, text in file_patterns(DATA).items()}
    for count in range(1, 6):
        found.update({key: (text, "added") for key, text in extra_patterns(count).items()})
    return found


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def run_patterns(n_starts: int, seed: int) -> None:
    env = load_environment("helsinki")
    prepare(env.graph)
    rng = random.Random(seed)
    props = sorted(env.names)
    outcome: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    times: dict[str, list[float]] = collections.defaultdict(list)
    cpu: dict[str, list[float]] = collections.defaultdict(list)  # this process's CPU time
    refused: list[str] = []
    for (family, count), (text, source) in sorted(patterns().items()):
        places = dict(zip(PLACEHOLDERS, rng.sample(props, len(PLACEHOLDERS))))
        task = ltl.parse_prefix(text, places)
        starts = [env.home_cell] + rng.sample(sorted(env.graph), n_starts - 1)
        for start in starts:
            began, began_cpu = time.perf_counter(), time.process_time()
            try:
                found = plan(env.graph, task, start)
                kind = "lasso" if found.cycle else "planned"
            except PlanningError as err:
                message = str(err)
                kind = "unsat" if any(p in message for p in PROVEN) else "refused"
                if kind == "refused":
                    refused.append(f"{family} x{count} from {start}: {message[:160]}")
            times[source].append((time.perf_counter() - began) * 1000)
            cpu[source].append((time.process_time() - began_cpu) * 1000)
            outcome[family][kind] += 1
    print(f"{'family':<30} {'plans':>6} {'lassos':>6} {'unsat':>6} {'refused':>7}")
    total = collections.Counter()
    for family, counts in sorted(outcome.items()):
        total.update(counts)
        print(f"{family:<30} {counts['planned']:>6} {counts['lasso']:>6} {counts['unsat']:>6} "
              f"{counts['refused']:>7}")
    cases = sum(total.values())
    answered = total["planned"] + total["lasso"] + total["unsat"]
    print(f"{len(outcome)} families, {cases} tasks: {answered / cases:.1%} planned or proven "
          f"unsatisfiable ({total['planned']} paths, {total['lasso']} lassos, {total['unsat']} "
          f"unsatisfiable), {total['refused']} refused")
    for clock, spent_by in (("planning time", times), ("CPU time", cpu)):
        for source, spent in [*spent_by.items(), ("all", spent_by["file"] + spent_by["added"])]:
            print(f"{clock} ({source} families, {len(spent)} tasks): p50 "
                  f"{statistics.median(spent):.1f} ms, p95 {percentile(spent, 95):.1f} ms, max "
                  f"{max(spent):.1f} ms")
    for line in refused:
        print("  refused:", line)


def run_lasso(n_cells: int, n_starts: int, seed: int) -> None:
    graph = cell_graph(n_cells, seed)
    task = ltl.parse_postfix(f"{LANDMARKS[0]} F G {LANDMARKS[1]} F G & {AVOID} ! G &")
    began = time.perf_counter()
    prepare(graph)
    prepared = (time.perf_counter() - began) * 1000
    rng = np.random.default_rng(seed + 1)
    starts = [int(c) for c in rng.choice(np.arange(7, n_cells), size=n_starts, replace=False)]
    first, rest = [], []
    for start in starts:
        for bucket in (first, rest):  # the first plan from a start builds its key graph
            began = time.perf_counter()
            found = plan(graph, task, start)
            bucket.append((time.perf_counter() - began) * 1000)
        assert found.cycle and ltl.accepts_lasso(task, [graph.nodes[c]["props"] for c in
                                                        found.cells[:-1]],
                                                 [graph.nodes[c]["props"] for c in found.cycle])
    print(f"{n_cells} cells, {ltl.to_infix(task)}: prepare() {prepared:.0f} ms; lasso p50 "
          f"{statistics.median(rest):.1f} ms, max {max(rest):.1f} ms (first from a start: p50 "
          f"{statistics.median(first):.1f} ms, max {max(first):.1f} ms); lap "
          f"{found.cycle_cost:.0f} m over {len(found.cycle)} cells")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if not DATA.exists():
        sys.exit(f"needs {DATA} (the shared data set)")
    run_patterns(args.starts, args.seed)
    run_lasso(5000, 10, args.seed)
