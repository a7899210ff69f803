"""`drone-mission`: fly, upload, download or export a mission from the command line, no ROS.

    drone-mission fly --address udpout:127.0.0.1:14550 --waypoints route.json --altitude 30
    drone-mission fly --address tcp:127.0.0.1:5760 --waypoints survey.plan --json
    drone-mission upload --address ADDR --waypoints FILE      (upload and verify only)
    drone-mission download --address ADDR [--plan OUT.plan]   (print or save the vehicle's)
    drone-mission export --waypoints route.json --plan OUT.plan

FILE is a JSON list of [lat, lon] (built into home, take-off, waypoints, land/RTL) or a
QGroundControl .plan file (flown as planned). Exit status 0 on success, 1 on a vehicle or
protocol failure (the reason on stderr), 2 on bad arguments or files.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from drone_bridge.mission import (END_ACTIONS, Mission, MissionFormatError, load_waypoint_file,
                                  save_plan, plan_to_json)
from drone_bridge.mission_protocol import MissionError, Timing
from drone_bridge.vehicle import Vehicle, VehicleError, read_signing_key


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="drone-mission", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="action", required=True)
    link = argparse.ArgumentParser(add_help=False)
    link.add_argument("--address", default="udpout:127.0.0.1:14550",
                      help="pymavlink address (udpout:/udpin:/tcp:HOST:PORT)")
    link.add_argument("--message-timeout", type=float, default=1.5,
                      help="mission protocol per-message timeout, s")
    link.add_argument("--item-timeout", type=float, default=0.25,
                      help="mission protocol per-item timeout, s")
    link.add_argument("--retries", type=int, default=5, help="resends before giving up")
    link.add_argument("--attempts", type=int, default=3,
                      help="whole-upload attempts (e.g. after a vehicle reboot)")
    link.add_argument("--connect-timeout", type=float, default=15.0,
                      help="seconds to wait for the vehicle's heartbeat")
    link.add_argument("--heartbeat-timeout", type=float, default=3.0,
                      help="seconds of silence that count as a lost link")
    link.add_argument("--signing-key", help="MAVLink 2 signing key, 64 hex digits (32 bytes)")
    link.add_argument("--signing-key-file", type=Path,
                      help="file holding the signing key (64 hex digits, or 32 bytes): keeps "
                           "it out of the process list")
    link.add_argument("--json", action="store_true", help="print JSON lines instead of text")
    source = argparse.ArgumentParser(add_help=False)
    source.add_argument("--waypoints", type=Path, required=True,
                        help="JSON list of [lat, lon], or a QGroundControl .plan file")
    source.add_argument("--altitude", type=float, default=30.0,
                        help="flight altitude above home, m")
    source.add_argument("--end", choices=sorted(END_ACTIONS), default="land",
                        help="what the mission ends with")
    fly = sub.add_parser("fly", parents=[link, source], help="upload, verify, arm, fly to the end")
    fly.add_argument("--speed", type=float, help="cruise speed, m/s (DO_CHANGE_SPEED)")
    fly.add_argument("--timeout", type=float, default=600.0,
                     help="give up if the mission is not done after this many seconds")
    sub.add_parser("upload", parents=[link, source], help="upload and verify only")
    download = sub.add_parser("download", parents=[link], help="read the vehicle's mission")
    download.add_argument("--plan", type=Path, help="write it as a .plan file here")
    export = sub.add_parser("export", parents=[source], help="write a .plan file, no vehicle")
    export.add_argument("--plan", type=Path, required=True, help="the .plan file to write")
    return parser


class _Printer:
    """Text or JSON-lines output of events."""

    def __init__(self, as_json: bool):
        self.as_json = as_json

    def __call__(self, event: str, line: str, **fields: object) -> None:
        if self.as_json:
            print(json.dumps({"event": event, **fields}), flush=True)
        else:
            print(line, flush=True)


def _vehicle(args: argparse.Namespace, out: _Printer) -> Vehicle:
    key = None
    if args.signing_key_file:
        try:
            key = read_signing_key(str(args.signing_key_file))
        except ValueError as exc:
            raise MissionFormatError(str(exc)) from None
    elif args.signing_key:
        try:
            key = bytes.fromhex(args.signing_key)
        except ValueError:
            raise MissionFormatError("--signing-key must be hex digits") from None
        if len(key) != 32:
            raise MissionFormatError("--signing-key must be 32 bytes (64 hex digits)")
    vehicle = Vehicle(args.address, heartbeat_timeout=args.heartbeat_timeout,
                      timing=Timing(args.message_timeout, args.item_timeout, args.retries),
                      signing_key=key, log=lambda text: out("log", text, message=text))
    vehicle.connect(args.connect_timeout)
    return vehicle


def _report(out: _Printer, reports: list) -> None:
    for r in reports:
        out(r.operation, f"{r.operation}: {r.items} items in {r.seconds:.3f} s, "
            f"{r.retransmissions} resends", items=r.items, seconds=round(r.seconds, 4),
            retransmissions=r.retransmissions, requests=sorted(r.request_kinds))


def _fly(args: argparse.Namespace, mission: Mission, out: _Printer) -> None:
    vehicle = _vehicle(args, out)
    mission = mission.for_autopilot(vehicle.autopilot.home_is_item_0)
    try:
        _report(out, vehicle.fly(mission, speed=args.speed, attempts=args.attempts))
        out("started", f"mission of {len(mission.items)} items started", total=len(mission.items))
        deadline = time.monotonic() + args.timeout
        announced = 0
        while True:
            done = vehicle.mission_done(mission)  # may complete the reached list
            for seq in vehicle.telemetry.reached[announced:]:
                item = mission.items[seq]
                out("reached", f"reached item {seq}/{mission.last_seq} {item.name} "
                    f"{item.lat:.7f},{item.lon:.7f}", seq=seq, command=item.name,
                    lat=item.lat, lon=item.lon)
                announced += 1
            if done:
                break
            if time.monotonic() > deadline:
                raise VehicleError(f"mission not done after {args.timeout:g} s")
            vehicle.check_link()
            vehicle.pump(0.1)
        out("done", f"mission done: {announced} items reached", reached=announced)
    finally:
        vehicle.close()


def _download(args: argparse.Namespace, out: _Printer) -> None:
    vehicle = _vehicle(args, out)
    try:
        items, report = vehicle.mission.download()
        _report(out, [report])
        for item in items:
            out("item", f"{item.seq} {item.name} frame {item.frame} {item.lat:.7f},"
                f"{item.lon:.7f} {item.z:g} m", seq=item.seq, command=item.command,
                frame=item.frame, x=item.x, y=item.y, z=item.z)
        if args.plan and items:
            ardupilot = vehicle.autopilot.home_is_item_0
            home = vehicle.telemetry.home or (items[0].lat, items[0].lon, items[0].z)
            save_plan(Mission(items, home, has_home_item=ardupilot), args.plan,
                      firmware_type=vehicle.autopilot.mav_autopilot)
    finally:
        vehicle.close()


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    out = _Printer(getattr(args, "json", False))
    try:
        if args.action == "download":
            _download(args, out)
            return 0
        mission = load_waypoint_file(args.waypoints, args.altitude, args.end)
        if args.action == "export":
            args.plan.write_text(plan_to_json(mission))
            out("exported", f"wrote {args.plan} ({len(mission.items)} items)",
                path=str(args.plan))
        elif args.action == "upload":
            vehicle = _vehicle(args, out)
            mission = mission.for_autopilot(vehicle.autopilot.home_is_item_0)
            try:
                _report(out, vehicle.mission.upload_verified(mission.items, args.attempts))
            finally:
                vehicle.close()
        else:
            _fly(args, mission, out)
        return 0
    except (MissionFormatError, OSError) as exc:
        print(f"drone-mission: {exc}", file=sys.stderr)
        return 2
    except (MissionError, VehicleError) as exc:
        print(f"drone-mission: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
