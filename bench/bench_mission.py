"""Mission upload time over loopback UDP against `drone-sitl`, clean and with packet loss.

    .venv/bin/python bench/bench_mission.py [--sizes 10 100 500] [--runs 5] [--loss 0 0.2]

For each loss rate it starts one drone-sitl process (ArduPilot-style requests, loss each way),
connects once, then times `MissionClient.upload` (MISSION_COUNT to MISSION_ACK ACCEPTED) for
each mission size. "cold" uploads 100 items as the first exchange on a new link (no round-trip
estimate yet, so a lost MISSION_COUNT waits the spec's 1.5 s); "warm" ones follow an earlier
exchange, as in a flight, where GUIDED precedes the upload. Prints one line per (loss, size,
kind): median / max seconds and resends. Aims: <= 0.5 s for 100 items clean, <= 3 s at
20% loss.
"""
from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from drone_bridge.mission import build_mission  # noqa: E402
from drone_bridge.vehicle import Vehicle  # noqa: E402

SITL = Path(sys.executable).parent / "drone-sitl"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def mission_items(n_waypoints: int):
    points = [(-35.3632 + 1e-4 * (i % 20), 149.1652 + 1e-4 * (i // 20))
              for i in range(n_waypoints)]
    return build_mission(points, 30.0).items


def summary(loss: float, size: int, kind: str, reports: list) -> str:
    times = [r.seconds for r in reports]
    resends = [r.retransmissions for r in reports]
    return (f"loss {loss:4.0%}  {size:4d} items  {kind}  median {statistics.median(times):6.3f} s"
            f"  max {max(times):6.3f} s  resends median {statistics.median(resends):5.0f}"
            f"  ({len(times)} runs)")


def bench_loss(loss: float, sizes: list[int], runs: int, seed: int,
               vehicle_item_timeout: float) -> list[str]:
    port = free_udp_port()
    sitl = subprocess.Popen([str(SITL), "--address", f"udpin:127.0.0.1:{port}", "--loss",
                             str(loss), "--seed", str(seed), "--item-timeout",
                             str(vehicle_item_timeout)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    lines = []
    try:
        address = f"udpout:127.0.0.1:{port}"
        cold = []
        for _ in range(runs):  # a new link each time: the first message waits up to 1.5 s
            vehicle = Vehicle(address)
            vehicle.connect(15.0)
            cold.append(vehicle.mission.upload(mission_items(100 - 3)))
            vehicle.close()
        lines.append(summary(loss, 100, "cold", cold))
        vehicle = Vehicle(address)
        vehicle.connect(15.0)
        vehicle.mission.upload(mission_items(7))  # times the link, as GUIDED does in a flight
        for size in sizes:
            items = mission_items(size - 3)  # home, take-off and land make up the size
            lines.append(summary(loss, size, "warm",
                                 [vehicle.mission.upload(items) for _ in range(runs)]))
        vehicle.close()
    finally:
        sitl.terminate()
        sitl.wait(5)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 500])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--loss", type=float, nargs="+", default=[0.0, 0.2])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--vehicle-item-timeout", type=float, default=0.25,
                        help="the SITL's own re-request timer, s (ArduPilot's is 1.0)")
    args = parser.parse_args()
    started = time.monotonic()
    for loss in args.loss:
        for line in bench_loss(loss, args.sizes, args.runs, args.seed,
                               args.vehicle_item_timeout):
            print(line, flush=True)
    print(f"total {time.monotonic() - started:.1f} s")


if __name__ == "__main__":
    main()
