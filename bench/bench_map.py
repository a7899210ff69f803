"""Map build benchmark: wall time and peak memory of building environments.

    .venv/bin/python bench/bench_map.py            # every case, each in a fresh process
    .venv/bin/python bench/bench_map.py --case helsinki-5000

Each case runs in its own interpreter so peak RSS is the case's own. "cold" is the first build
in the process (includes reading the OSM file, untraced); "warm" the median of the next builds
(the OSM extract is cached per process, the Voronoi graph is rebuilt). tracemalloc peak counts
Python and numpy allocations during a second cold build (GEOS's own are not traced); RSS is the
process's peak resident size, imports included.
"""
from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc

CASES = {
    "helsinki": ("helsinki", {}),
    "helsinki-5000": ("helsinki", {"n_seeds": 5000}),
    "helsinki-20000": ("helsinki", {"n_seeds": 20000, "radius": 1000}),
    "prc-xml": ("prc", {}),
    "boston": ("boston", {}),
}


def measure(case: str, repeats: int) -> dict:
    from osm_map_server.environment import load_environment
    from osm_map_server.interfaces import environment_to_json
    from osm_map_server.osm import read_osm

    spec, overrides = CASES[case]
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    env = load_environment(spec, **overrides)
    cold = time.perf_counter() - start
    read_osm.cache_clear()  # trace a cold build too, apart from the timed one (tracing is slow)
    tracemalloc.start()
    load_environment(spec, **overrides)
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    warm = []
    for _ in range(repeats):
        start = time.perf_counter()
        load_environment(spec, **overrides)
        warm.append(time.perf_counter() - start)
    start = time.perf_counter()
    payload = environment_to_json(env)
    to_json = time.perf_counter() - start
    return {"case": case, "cells": env.graph.number_of_nodes(),
            "edges": env.graph.number_of_edges(), "landmarks": len(env.landmarks),
            "cold_s": cold, "warm_s": statistics.median(warm) if warm else None,
            "traced_peak_mb": traced_peak / 2**20,
            "rss_imports_mb": rss_before / 1024,
            "rss_peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "json_kb": len(payload.encode()) / 1024, "to_json_s": to_json}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", choices=sorted(CASES), help="run one case in this process")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if args.case:
        print(json.dumps(measure(args.case, args.repeats)))
        return
    print(f"{'case':<16}{'cells':>7}{'edges':>7}{'cold s':>8}{'warm s':>8}{'traced MB':>11}"
          f"{'RSS MB':>8}{'(imports)':>10}{'JSON KB':>9}")
    for case in CASES:
        done = subprocess.run([sys.executable, __file__, "--case", case, "--repeats",
                               str(args.repeats)], capture_output=True, text=True)
        if done.returncode:
            print(f"{case:<16} failed: {done.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(done.stdout)
        print(f"{case:<16}{r['cells']:>7}{r['edges']:>7}{r['cold_s']:>8.2f}{r['warm_s']:>8.2f}"
              f"{r['traced_peak_mb']:>11.1f}{r['rss_peak_mb']:>8.0f}{r['rss_imports_mb']:>10.0f}"
              f"{r['json_kb']:>9.0f}")


if __name__ == "__main__":
    main()
