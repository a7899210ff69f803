"""Instruction to mission: time from an instruction published on /instruction to its mission
accepted and verified on the vehicle (/mission/status "starting"), after discovery, through the
whole graph (parser, planner, bridge, SITL over UDP). Each instruction replaces the last one's
mission in flight, as a user redirecting the drone would.

Run by hand: .venv/bin/python bench/bench_e2e.py [--n 20] [--env helsinki]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import bringup  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--env", default="helsinki")
    args = ap.parse_args()
    os.environ.update(bringup.ros_environment(bringup.pick_domain_id()))
    env = bringup.load_environment_cached(args.env)
    run_dir = Path(tempfile.mkdtemp(prefix="bench-e2e-"))
    graph = subprocess.Popen([sys.executable, str(ROOT / "bringup.py"), "--env", args.env,
                              "--run-dir", str(run_dir), "--speedup", "5"],
                             stdout=open(run_dir / "bringup.out", "w"), stderr=subprocess.STDOUT)
    sup = bringup.Supervisor(None)
    try:
        sup.spin_until(lambda: "graph ready" in (run_dir / "bringup.out").read_text(), 180,
                       "the graph")
        latencies = []
        for i in range(args.n):
            goal = env.landmarks[i % len(env.landmarks)].name
            instruction_id = f"bench-{i}"
            sup.send(f"Fly to {goal}", instruction_id, 30)
            sent = time.perf_counter()
            sup.await_result("/mission/status", instruction_id, 60,
                             f"mission {instruction_id} on the vehicle",
                             lambda r: r["state"] in ("starting", "flying", "done"))
            latencies.append(time.perf_counter() - sent)
            print(f"{instruction_id}: Fly to {goal}: {latencies[-1] * 1000:.0f} ms")
        q = statistics.quantiles(latencies, n=10)
        print(f"\ninstruction -> mission accepted, {len(latencies)} instructions: "
              f"p50 {statistics.median(latencies) * 1000:.0f} ms, p90 {q[-1] * 1000:.0f} ms, "
              f"max {max(latencies) * 1000:.0f} ms")
    finally:
        sup.close()
        graph.send_signal(2)
        graph.wait(30)


if __name__ == "__main__":
    main()
