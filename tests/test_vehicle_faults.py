"""Vehicle faults against `drone-sitl` in its own process over real UDP (issue 12): a reboot in
the middle of the upload, 40% loss each way, a wrong signing key, and a replay of captured
signed packets after the simulator restarts. Each failure names its cause; a vehicle is never
left armed on the ground."""
from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from drone_bridge.vehicle import MAX_SENDS, SigningRejected, Vehicle, sends_needed  # noqa: E402
from test_mission_protocol import HOME, SITL, free_udp_port, start_sitl  # noqa: E402

CLI = str(Path(sys.executable).with_name("drone-mission"))
TIMEOUT = 180  # process deadlines on a loaded machine; never asserted as durations
KEY = bytes(range(32))


def twenty_waypoints(tmp_path: Path) -> Path:
    points = [[HOME[0] + 2e-4 * (i % 5), HOME[1] + 2e-4 * (i // 5)] for i in range(20)]
    path = tmp_path / "route20.json"
    path.write_text(json.dumps(points))
    return path


def fly(address: str, route: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([CLI, "fly", "--address", address, "--waypoints", str(route),
                           "--altitude", "10", "--json", "--connect-timeout", "30", *extra],
                          capture_output=True, text=True, timeout=TIMEOUT)


def reached(done: subprocess.CompletedProcess) -> list[int]:
    return [json.loads(line)["seq"] for line in done.stdout.splitlines()
            if line.startswith("{") and json.loads(line)["event"] == "reached"]


def logs(done: subprocess.CompletedProcess) -> list[str]:
    return [json.loads(line)["message"] for line in done.stdout.splitlines()
            if line.startswith("{") and json.loads(line)["event"] == "log"]


def test_a_reboot_mid_upload_is_recognised_and_the_start_begins_again(spawn, tmp_path) -> None:
    """The retried upload succeeds after the reboot, but the reboot also reset the mode to
    STABILIZE: the sequence notices (boot clock back, mode reset), starts over from GUIDED,
    and the mission is flown to the end (never armed in STABILIZE and left on the ground)."""
    address, _ = start_sitl(spawn, "--speedup", "50", "--reboot-after-items", "10")
    done = fly(address, twenty_waypoints(tmp_path))
    assert done.returncode == 0, done.stderr + done.stdout
    assert reached(done) == list(range(1, 23))
    said = logs(done)
    assert any("the vehicle restarted" in line for line in said), said
    assert any("starting the mission over" in line for line in said), said


def test_after_a_reboot_the_start_over_waits_for_the_new_gps_fix(spawn, tmp_path) -> None:
    """A restarted vehicle has no fix for a while (60 simulated s, 1.2 s at speedup 50) and
    refuses GUIDED until it has one: the position heard before the restart must not count."""
    address, _ = start_sitl(spawn, "--speedup", "50", "--reboot-after-items", "10",
                            "--gps-delay", "60")
    done = fly(address, twenty_waypoints(tmp_path))
    assert done.returncode == 0, done.stderr + done.stdout
    assert reached(done) == list(range(1, 23))
    assert any("starting the mission over" in line for line in logs(done))


@pytest.mark.parametrize("seed", [11, 12])
def test_twenty_waypoints_complete_at_forty_percent_loss_each_way(spawn, tmp_path, seed) -> None:
    """Commands are confirmed by the mode and arming the heartbeats show when their acks are
    lost (bench/bench_vehicle_faults.py flies 10 seeds and prints the figures)."""
    address, _ = start_sitl(spawn, "--speedup", "50", "--loss", "0.4", "--seed", str(seed))
    done = fly(address, twenty_waypoints(tmp_path))
    assert done.returncode == 0, done.stderr + done.stdout
    assert reached(done) == list(range(1, 23))


def test_a_request_is_sent_more_often_the_lossier_the_link() -> None:
    assert sends_needed(0.0, 6) == 6
    assert sends_needed(0.1, 6) == 6  # 0.1 ** 6 is already under the 1e-4 aimed at
    assert sends_needed(0.4, 6) == 11  # 0.4 ** 11 = 4e-5, 0.4 ** 10 = 1e-4 and a bit
    assert sends_needed(0.99, 6) == sends_needed(1.0, 6) == MAX_SENDS
    assert sends_needed(0.4, 30) == 30


def test_the_links_measured_loss_sets_how_often_a_command_is_sent(spawn) -> None:
    """A seed whose first DO_SET_MODE was lost six times over (40% each way) failed a flight
    with five resends; the vehicle's sequence numbers show the loss, and it is resent more."""
    sends = {}
    for loss in ("0", "0.4"):
        address, _ = start_sitl(spawn, "--speedup", "50", "--loss", loss, "--seed", "3")
        vehicle = Vehicle(address)
        vehicle.connect(30.0)
        vehicle.pump(2.0)  # enough telemetry for the loss to show in the sequence numbers
        sends[loss] = vehicle.sends()
        vehicle.close()
    assert sends["0"] == 6
    assert 8 <= sends["0.4"] <= MAX_SENDS, sends


def test_a_wrong_signing_key_says_signed_traffic_was_rejected(spawn, tmp_path) -> None:
    address, _ = start_sitl(spawn, "--signing-key", KEY.hex(), "--signing-store",
                            str(tmp_path / "signing.json"))
    vehicle = Vehicle(address, signing_key=bytes(32))
    with pytest.raises(SigningRejected, match="signed traffic seen and rejected: .* signed "
                       "packets whose signature does not match our key"):
        vehicle.connect(4.0)
    vehicle.close()
    unsigned = Vehicle(address)  # no key: heartbeats pass, commands get no answer
    unsigned.connect(30.0)
    with pytest.raises(Exception, match="the vehicle signs its messages and ours go out "
                       "unsigned"):
        unsigned.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=0.3)
    unsigned.close()


def _signed_command(key: bytes) -> tuple[mavutil.mavfile, bytes]:
    """A signed REQUEST_MESSAGE packet as a capture would hold it, and a link that signs. Its
    sender's clock runs 10 minutes ahead, so that the spec's other rule (a new stream may be
    at most a minute behind) cannot be what refuses it, however slow the machine."""
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = key, True, 7
    mav.signing.timestamp = int((time.time() + 600 - 1420070400) * 100_000)
    msg = mav.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                  mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    return mav, bytes(msg.pack(mav))


def _answered(port: int, packet: bytes, key: bytes) -> bool:
    """Send the captured packet to the SITL (after our heartbeats make it answer us); was it
    acknowledged?"""
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda m, i: True)
    try:
        deadline = time.monotonic() + 30
        while conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is None:
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            assert time.monotonic() < deadline, "no heartbeat from the SITL"
        conn.write(packet)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=3.0)
        return ack is not None and ack.command == mavlink.MAV_CMD_REQUEST_MESSAGE
    finally:
        conn.close()


def test_captured_signed_packets_are_refused_after_a_restart(spawn, tmp_path) -> None:
    """The signing spec: timestamps are persisted, so a packet replayed after a restart is
    older than the last one accepted from its stream and is refused."""
    store = tmp_path / "signing.json"
    _, packet = _signed_command(KEY)
    port = free_udp_port()
    flags = ["--address", f"udpin:127.0.0.1:{port}", "--signing-key", KEY.hex(),
             "--signing-store", str(store)]
    first = spawn(SITL, *flags, name="drone-sitl")
    assert _answered(port, packet, KEY)
    assert not _answered(port, packet, KEY)  # a replay to the same process: refused
    first.stop()
    assert json.loads(store.read_text())["streams"], "no stream timestamp was saved"
    spawn(SITL, *flags, name="drone-sitl")
    assert not _answered(port, packet, KEY)  # ... and to the restarted one
    fresh = free_udp_port()  # without the store, the restarted vehicle would take it
    spawn(SITL, "--address", f"udpin:127.0.0.1:{fresh}", "--signing-key", KEY.hex(),
          "--signing-store", str(tmp_path / "other.json"), name="drone-sitl")
    assert _answered(fresh, packet, KEY)
