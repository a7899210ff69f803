"""Vehicle faults, counted: 20-waypoint flights at 40% loss each way over seeded runs, and the
resends of an upload over a slow link (300 ms each way) with the round-trip-adapted timeouts.

    .venv/bin/python bench/bench_vehicle_faults.py [--runs 10] [--loss 0.4] [--delay 300]

Flights: one drone-sitl (speedup 50, --loss each way, seed s) and `drone-mission fly` of 20
waypoints (home, take-off, 20 waypoints, land) per seed; prints each run's outcome, wall time,
the failure's cause and where the vehicle was left (a second client reads its heartbeats once
drone-mission has exited), then "k of n complete" and how many were left armed on the ground
(targets: >= 9 of 10 at 40%, none left armed on the ground). Slow link: a
warm upload and verification of 23 items, printing the resends (a fixed 250 ms item timeout
resends every item when the round trip is 600 ms).
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from drone_bridge.mission import build_mission  # noqa: E402
from drone_bridge.vehicle import LinkLost, Vehicle  # noqa: E402

BIN = Path(sys.executable).parent
HOME = (47.397742, 8.545594, 488.0)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sitl(port: int, *flags: str) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "drone-sitl"), "--address", f"udpin:127.0.0.1:{port}",
                             "--home", ",".join(map(str, HOME)), *flags],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def route(n: int) -> list[list[float]]:
    return [[HOME[0] + 2e-4 * (i % 5), HOME[1] + 2e-4 * (i // 5)] for i in range(n)]


def left_as(address: str, settle: float = 10.0) -> str:
    """Where the vehicle ended up: read by a fresh client, allowing `settle` seconds for a
    landing under way to end in the disarm at touchdown."""
    vehicle = Vehicle(address)
    try:
        vehicle.connect(30.0)
    except LinkLost as exc:
        vehicle.close()
        return f"unknown ({exc})"
    try:
        deadline = time.monotonic() + settle
        while vehicle.telemetry.armed and time.monotonic() < deadline:
            vehicle.pump(0.2)
        t = vehicle.telemetry
    finally:
        vehicle.close()
    return (("ARMED on the ground" if t.on_ground else "armed in the air") if t.armed
            else "disarmed on the ground")


def lossy_flight(seed: int, loss: float, route_file: Path) -> tuple[bool, float, str, str]:
    port = free_udp_port()
    vehicle = sitl(port, "--speedup", "50", "--loss", str(loss), "--seed", str(seed))
    started = time.monotonic()
    try:
        done = subprocess.run([str(BIN / "drone-mission"), "fly", "--address",
                               f"udpout:127.0.0.1:{port}", "--waypoints", str(route_file),
                               "--altitude", "10", "--connect-timeout", "30"],
                              capture_output=True, text=True, timeout=600)
        seconds = time.monotonic() - started
        left = left_as(f"udpout:127.0.0.1:{port}")
    finally:
        vehicle.terminate()
        vehicle.wait(5)
    ok = done.returncode == 0
    why = done.stdout.strip().splitlines()[-1] if ok else done.stderr.strip()
    return ok, seconds, why, left


def slow_link_resends(delay_ms: float) -> str:
    port = free_udp_port()
    vehicle_process = sitl(port, "--delay", str(delay_ms), "--item-timeout", "1.0")
    try:
        vehicle = Vehicle(f"udpout:127.0.0.1:{port}")
        vehicle.connect(30.0)
        items = build_mission([tuple(p) for p in route(20)], 30.0).items
        vehicle.mission.upload(items)  # the first transfer measures the round trip
        upload, verify = vehicle.mission.upload_verified(items, attempts=1)
        srtt = vehicle.rtt.srtt or 0.0
        vehicle.close()
    finally:
        vehicle_process.terminate()
        vehicle_process.wait(5)
    return (f"delay {delay_ms:g} ms each way: round trip {srtt * 1000:.0f} ms; {len(items)} "
            f"items uploaded in {upload.seconds:.2f} s with {upload.retransmissions} resends, "
            f"verified with {verify.retransmissions}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--loss", type=float, default=0.4)
    parser.add_argument("--delay", type=float, default=300.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        route_file = Path(tmp) / "route.json"
        route_file.write_text(json.dumps(route(20)))
        completed = left_armed = 0
        for seed in range(1, args.runs + 1):
            ok, seconds, why, left = lossy_flight(seed, args.loss, route_file)
            completed += ok
            left_armed += left == "ARMED on the ground"
            print(f"seed {seed:2d}: {'done  ' if ok else 'FAILED'} {seconds:5.1f} s  vehicle "
                  f"{left}  {why}", flush=True)
        print(f"{completed} of {args.runs} 20-waypoint flights complete at {args.loss:.0%} "
              f"loss each way; {left_armed} vehicles left armed on the ground")
    print(slow_link_resends(args.delay))


if __name__ == "__main__":
    main()
