"""`drone-mission` as its own process against `drone-sitl` over real UDP: fly a JSON route and
an exported .plan to the end with every item reached in order, complete under 20% loss each
way, fail cleanly (never hang) when the vehicle disappears, and reject bad files."""
from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

from test_mission_protocol import HOME, SITL, start_sitl

CLI = str(Path(sys.executable).with_name("drone-mission"))
FAST = ("--speedup", "50")
TIMEOUT = 120  # process deadline on a loaded machine; never asserted as a duration


def small_route(tmp_path: Path) -> Path:
    """Three waypoints 20-30 m apart near HOME."""
    points = [[HOME[0] + 2e-4, HOME[1]], [HOME[0] + 2e-4, HOME[1] + 3e-4],
              [HOME[0], HOME[1] + 3e-4]]
    path = tmp_path / "route.json"
    path.write_text(json.dumps(points))
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CLI, *args], capture_output=True, text=True, timeout=TIMEOUT)


def events(stdout: str) -> list[dict]:
    return [json.loads(line) for line in stdout.splitlines() if line.startswith("{")]


def test_fly_reaches_every_item_in_order_and_lands(spawn, tmp_path) -> None:
    address, _ = start_sitl(spawn, *FAST)
    done = run_cli("fly", "--address", address, "--waypoints", str(small_route(tmp_path)),
                   "--altitude", "10", "--json", "--connect-timeout", "30")
    assert done.returncode == 0, done.stderr + done.stdout
    log = events(done.stdout)
    reached = [e["seq"] for e in log if e["event"] == "reached"]
    # 0 home, 1 takeoff, 2-4 the three waypoints, 5 land
    assert reached == [1, 2, 3, 4, 5]
    assert [e["command"] for e in log if e["event"] == "reached"] == \
        ["TAKEOFF", "WAYPOINT", "WAYPOINT", "WAYPOINT", "LAND"]
    assert log[-1]["event"] == "done"
    upload = next(e for e in log if e["event"] == "upload")
    assert upload["items"] == 6 and upload["requests"] == ["MISSION_REQUEST"]


def test_fly_an_exported_plan_file_ending_in_rtl(spawn, tmp_path) -> None:
    plan = tmp_path / "route.plan"
    exported = run_cli("export", "--waypoints", str(small_route(tmp_path)), "--plan", str(plan),
                       "--altitude", "12", "--end", "rtl")
    assert exported.returncode == 0, exported.stderr
    assert json.loads(plan.read_text())["fileType"] == "Plan"
    address, _ = start_sitl(spawn, *FAST, "--request-style", "px4")
    done = run_cli("fly", "--address", address, "--waypoints", str(plan), "--connect-timeout",
                   "30")
    assert done.returncode == 0, done.stderr + done.stdout
    lines = [line for line in done.stdout.splitlines() if line.startswith("reached item")]
    assert [line.split()[2] for line in lines] == ["1/5", "2/5", "3/5", "4/5", "5/5"]
    assert "RTL" in lines[-1] and "mission done" in done.stdout


def test_fly_completes_with_twenty_percent_loss_each_way(spawn, tmp_path) -> None:
    address, _ = start_sitl(spawn, *FAST, "--loss", "0.2", "--seed", "3")
    done = run_cli("fly", "--address", address, "--waypoints", str(small_route(tmp_path)),
                   "--altitude", "10", "--json", "--connect-timeout", "30")
    assert done.returncode == 0, done.stderr + done.stdout
    assert [e["seq"] for e in events(done.stdout) if e["event"] == "reached"] == [1, 2, 3, 4, 5]


def test_vehicle_gone_mid_flight_is_a_clear_failure_not_a_hang(spawn, tmp_path) -> None:
    address, sitl = start_sitl(spawn, "--speedup", "2")
    fly = subprocess.Popen([CLI, "fly", "--address", address, "--waypoints",
                            str(small_route(tmp_path)), "--altitude", "10", "--json",
                            "--heartbeat-timeout", "1.5", "--connect-timeout", "30"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in fly.stdout:  # wait until the mission is under way
            if '"event": "started"' in line:
                break
        sitl.stop()
        _, err = fly.communicate(timeout=TIMEOUT)
    finally:
        if fly.poll() is None:
            fly.kill()
    assert fly.returncode == 1
    assert "LinkLost" in err and "heartbeat" in err


def test_bad_files_and_unreachable_vehicles_exit_with_a_reason(tmp_path) -> None:
    missing = run_cli("fly", "--waypoints", str(tmp_path / "nope.json"))
    assert missing.returncode == 2 and "nope.json" in missing.stderr
    bad = tmp_path / "bad.json"
    bad.write_text('{"not": "a list"}')
    assert "list" in run_cli("export", "--waypoints", str(bad), "--plan", "x.plan").stderr
    silent = run_cli("upload", "--address", "udpout:127.0.0.1:9", "--waypoints",
                     str(small_route(tmp_path)), "--connect-timeout", "1")
    assert silent.returncode == 1 and "no heartbeat" in silent.stderr


def test_fly_over_tcp_as_with_arducopter_sitl(spawn, tmp_path) -> None:
    """ArduCopter SITL serves tcp:127.0.0.1:5760; the same client code must work over TCP."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    spawn(SITL, "--address", f"tcpin:127.0.0.1:{port}", "--home", ",".join(map(str, HOME)),
          *FAST, name="drone-sitl")
    done = run_cli("fly", "--address", f"tcp:127.0.0.1:{port}", "--waypoints",
                   str(small_route(tmp_path)), "--altitude", "10", "--json",
                   "--connect-timeout", "30")
    assert done.returncode == 0, done.stderr + done.stdout
    assert [e["seq"] for e in events(done.stdout) if e["event"] == "reached"] == [1, 2, 3, 4, 5]


def test_fly_a_px4_vehicle_with_its_modes_and_take_off_sequence(spawn, tmp_path) -> None:
    """drone-sitl as PX4 (--autopilot px4): the client reads PX4 from the heartbeat, uploads
    without a home item (PX4's item 0 is the take-off), arms and switches to AUTO.MISSION."""
    address, _ = start_sitl(spawn, *FAST, "--autopilot", "px4", "--request-style", "px4")
    done = run_cli("fly", "--address", address, "--waypoints", str(small_route(tmp_path)),
                   "--altitude", "10", "--json", "--connect-timeout", "30")
    assert done.returncode == 0, done.stderr + done.stdout
    log = events(done.stdout)
    assert any("(PX4)" in e.get("message", "") for e in log if e["event"] == "log")
    upload = next(e for e in log if e["event"] == "upload")
    assert upload["items"] == 5 and upload["requests"] == ["MISSION_REQUEST_INT"]
    reached = [(e["seq"], e["command"]) for e in log if e["event"] == "reached"]
    assert reached == [(0, "TAKEOFF"), (1, "WAYPOINT"), (2, "WAYPOINT"), (3, "WAYPOINT"),
                       (4, "LAND")]
