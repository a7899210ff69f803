"""drone-sitl with the clients drone users already run, over real UDP: MAVSDK 3.x (the gRPC
wrapper and its bundled mavsdk_server) and MAVProxy (driven as a person would, on a terminal).
Each test skips, saying why, when its client package is not installed."""
from __future__ import annotations

import asyncio
import math
import os
import pty
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from test_mission_protocol import HOME, SITL, free_udp_port

TIMEOUT = 120.0  # deadlines on a loaded machine; never asserted as durations


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def offset(north: float, east: float) -> tuple[float, float]:
    return (HOME[0] + north / 111_320.0,
            HOME[1] + east / (111_320.0 * math.cos(math.radians(HOME[0]))))


# ----- MAVSDK -----
async def mavsdk_flight(port: int) -> dict:
    """Upload a mission with speeds (MAVSDK turns them into DO_CHANGE_SPEED with z = NaN),
    read it back, take off, start it and follow its progress to the end."""
    from mavsdk import System

    drone = System(port=free_tcp_port())
    await drone.connect(system_address=f"udpin://127.0.0.1:{port}")
    server = drone._server_process  # the mavsdk_server it started: ended (and reaped) below
    try:
        return await _fly_with(drone)
    finally:
        server.kill()
        server.wait()


async def _fly_with(drone) -> dict:
    from mavsdk.mission import MissionItem, MissionPlan

    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    nan = float("nan")
    points = [offset(30, 0), offset(30, 30), offset(0, 30)]
    plan = MissionPlan([MissionItem(lat, lon, 10.0, 4.0, True, nan, nan,
                                    MissionItem.CameraAction.NONE, nan, nan, nan, nan, nan,
                                    MissionItem.VehicleAction.NONE) for lat, lon in points])
    await drone.mission.set_return_to_launch_after_mission(False)
    await drone.mission.upload_mission(plan)
    # Mission.download_mission() refuses ArduPilot's frame 3 ("Waypoint frame not
    # supported", MAVSDK issue 2735, on ArduPilot SITL as here): MissionRaw reads it.
    stored = await drone.mission_raw.download_mission()
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok:
            break
    await drone.action.arm()
    await drone.action.set_takeoff_altitude(8.0)
    await drone.action.takeoff()
    async for position in drone.telemetry.position():
        if position.relative_altitude_m > 6.0:
            break
    await drone.mission.start_mission()
    progress = []
    async for step in drone.mission.mission_progress():
        progress.append((step.current, step.total))
        if step.total and step.current == step.total:
            break
    return {"stored": stored, "progress": progress, "points": points,
            "finished": await drone.mission.is_mission_finished()}


@pytest.mark.parametrize("style", ["ardupilot", "px4"])
def test_mavsdk_uploads_with_speeds_downloads_and_flies_to_the_end(spawn, style) -> None:
    pytest.importorskip("mavsdk", reason="MAVSDK (pip mavsdk<4) is not installed")
    port = free_udp_port()  # drone-sitl sends to MAVSDK, which listens (udpin)
    spawn(SITL, "--address", f"udpout:127.0.0.1:{port}", "--home", ",".join(map(str, HOME)),
          "--speedup", "20", "--request-style", style, name="drone-sitl")
    result = asyncio.run(asyncio.wait_for(mavsdk_flight(port), TIMEOUT))
    stored = result["stored"]
    speeds = [item for item in stored if item.command == 178]  # MAV_CMD_DO_CHANGE_SPEED
    assert speeds and all(item.param2 == 4.0 and math.isnan(item.z) for item in speeds)
    waypoints = [item for item in stored[1:] if item.command == 16]
    assert waypoints and {item.frame for item in waypoints} == {3}  # as ArduPilot answers
    for item in waypoints:
        assert any(abs(item.x - round(lat * 1e7)) <= 1 and abs(item.y - round(lon * 1e7)) <= 1
                   for lat, lon in result["points"]), item
    assert result["progress"][-1][0] == result["progress"][-1][1] > 0
    assert result["finished"]


# ----- MAVProxy -----
class Terminal:
    """MAVProxy on a pseudo-terminal, as a person runs it: type a command, read the screen."""

    def __init__(self, port: int, workdir: Path):
        script = Path(sys.executable).with_name("mavproxy.py")
        self.fd, child = pty.openpty()
        self.proc = subprocess.Popen(
            [sys.executable, str(script), f"--master=udpout:127.0.0.1:{port}",
             "--default-modules=param,wp,fence,arm,mode,cmdlong,misc",
             f"--state-basedir={workdir}"],
            stdin=child, stdout=child, stderr=child, cwd=workdir, start_new_session=True)
        os.close(child)
        self.screen = ""

    def wait_for(self, text: str, timeout: float = TIMEOUT, after: int = 0) -> int:
        """Read until `text` shows after position `after`; where it ends."""
        deadline = time.monotonic() + timeout
        while (found := self.screen.find(text, after)) < 0:
            if time.monotonic() > deadline:
                pytest.fail(f"MAVProxy never printed {text!r}:\n{self.screen[-3000:]}")
            if select.select([self.fd], [], [], 0.1)[0]:
                try:
                    self.screen += os.read(self.fd, 65536).decode(errors="replace")
                except OSError:
                    pass
        return found + len(text)

    def type(self, command: str) -> int:
        mark = len(self.screen)
        os.write(self.fd, (command + "\n").encode())
        return mark

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()
        os.close(self.fd)


def test_mavproxy_fetches_and_sets_parameters_and_loads_and_lists_waypoints(spawn,
                                                                             tmp_path) -> None:
    pytest.importorskip("MAVProxy", reason="MAVProxy is not installed")
    port = free_udp_port()
    sitl = spawn(SITL, "--address", f"udpin:127.0.0.1:{port}", "--home",
                 ",".join(map(str, HOME)), "--speedup", "10", name="drone-sitl")
    (tmp_path / "mission.txt").write_text(
        "QGC WPL 110\n"
        f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME[0]}\t{HOME[1]}\t{HOME[2]}\t1\n"
        f"1\t0\t3\t22\t0\t0\t0\t0\t{HOME[0]}\t{HOME[1]}\t10\t1\n"
        f"2\t0\t3\t16\t0\t0\t0\t0\t47.398\t8.5456\t10\t1\n"
        f"3\t0\t3\t21\t0\t0\t0\t0\t47.398\t8.5456\t0\t1\n")
    term = Terminal(port, tmp_path)
    try:
        term.wait_for("online system 1")
        term.wait_for("Received 17 parameters")  # MAVProxy fetches them on connect
        mark = term.type("param fetch")
        term.wait_for("Received 17 parameters", after=mark)
        mark = term.type("param show WPNAV_SPEED")
        term.wait_for("WPNAV_SPEED      1000.0", after=mark)
        term.type("param set WPNAV_SPEED 500")
        deadline = time.monotonic() + TIMEOUT  # `show` reads MAVProxy's copy: ask until the
        while "WPNAV_SPEED      500.0" not in term.screen[mark:]:  # vehicle's answer is in
            assert time.monotonic() < deadline, term.screen[-2000:]
            mark = term.type("param show WPNAV_SPEED")
            term.wait_for("WPNAV_SPEED ", after=mark)
        mark = term.type("wp load mission.txt")
        term.wait_for("MISSION_ACK: TYPE_MISSION: ACCEPTED", after=mark)
        mark = term.type("wp list")
        end = term.wait_for("Saved 4 waypoints", after=mark)
        listing = term.screen[mark:end]
        assert "22 3 47.3977420000 8.5455940000 10.000000" in listing, listing
        assert "21 3 47.3980000000 8.5456000000 0.000000" in listing, listing
        screen = term.screen
    finally:
        term.close()
    assert "fence breach" not in screen and "Arming checks disabled" not in screen
    assert "Unable to find parameter" not in screen
    assert "parameter WPNAV_SPEED = 500" in sitl.output()
