"""The bridge's mission protocol client against `drone-sitl` in its own process over real UDP:
both request styles, 20% loss each way, a reboot mid-upload, signing, error acks by name, and
an independent download (raw pymavlink written here, not our client) that reads back exactly
what the client uploaded."""
from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import socket  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from drone_bridge.mission import (MAV_FRAME_GLOBAL_RELATIVE_ALT, MissionItem,  # noqa: E402
                                  build_mission, frame_family)
from drone_bridge.mission_protocol import (MissionRejected, MissionTimeout, Timing)  # noqa: E402
from drone_bridge.vehicle import Vehicle  # noqa: E402

SITL = str(Path(sys.executable).with_name("drone-sitl"))
HOME = (47.397742, 8.545594, 488.0)
KEY_HEX = "42" * 32
CONNECT_TIMEOUT = 30.0  # a loaded 2-core machine may take seconds to start a process


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_sitl(spawn, *flags: str):
    """drone-sitl on a free port: (the address a ground station connects to, the process)."""
    port = free_udp_port()
    process = spawn(SITL, "--address", f"udpin:127.0.0.1:{port}", "--home",
                    ",".join(map(str, HOME)), *flags, name="drone-sitl")
    return f"udpout:127.0.0.1:{port}", process


def route(n: int) -> list[tuple[float, float]]:
    return [(HOME[0] + 2e-4 * (i % 10), HOME[1] + 2e-4 * (i // 10)) for i in range(n)]


def connected(address: str, **kwargs) -> Vehicle:
    logs: list[str] = []
    vehicle = Vehicle(address, log=logs.append, **kwargs)
    vehicle.logs = logs
    vehicle.connect(CONNECT_TIMEOUT)
    return vehicle


def independent_download(address: str, timeout: float = 20.0) -> list[tuple]:
    """The mission protocol download written from the spec with bare pymavlink (one request
    at a time, resent on silence), as another ground station would do it."""
    conn = mavutil.mavlink_connection(address, source_system=254, source_component=191)
    try:
        deadline = time.monotonic() + timeout
        conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID,
                                0, 0, 0)
        assert conn.wait_heartbeat(timeout=timeout) is not None
        count = None
        while count is None and time.monotonic() < deadline:
            conn.mav.mission_request_list_send(conn.target_system, conn.target_component)
            msg = conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=0.5)
            count = msg.count if msg else None
        items = []
        while len(items) < count and time.monotonic() < deadline:
            conn.mav.mission_request_int_send(conn.target_system, conn.target_component,
                                              len(items))
            msg = conn.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=0.5)
            if msg is not None and msg.seq == len(items):
                items.append((msg.seq, msg.command, msg.frame, msg.x, msg.y, round(msg.z, 2)))
        conn.mav.mission_ack_send(conn.target_system, conn.target_component, 0)
        assert len(items) == count, "independent download did not finish"
        return items
    finally:
        conn.close()


def as_rows(items: list[MissionItem]) -> list[tuple]:
    """Items as stored: the frame as its float twin (ArduPilot answers 3 for an uploaded 6)."""
    return [(i.seq, i.command, frame_family(i.frame), i.x, i.y, round(i.z, 2)) for i in items]


@pytest.mark.parametrize("style, request_kind", [("ardupilot", "MISSION_REQUEST"),
                                                 ("px4", "MISSION_REQUEST_INT")])
def test_upload_in_both_request_styles_reads_back_the_same(spawn, style, request_kind) -> None:
    address, _ = start_sitl(spawn, "--request-style", style)
    vehicle = connected(address)
    mission = build_mission(route(30), 25.0)
    upload, verify = vehicle.mission.upload_verified(mission.items)
    assert upload.request_kinds == {request_kind}
    assert upload.items == verify.items == len(mission.items) == 33
    stored, _ = vehicle.mission.download()
    vehicle.close()
    # home (item 0) is the vehicle's own; everything after it is what we sent, in the frame
    # numbers ArduPilot answers with (3, MAV_FRAME_GLOBAL_RELATIVE_ALT, for the uploaded 6)
    assert as_rows(stored)[1:] == as_rows(mission.items)[1:]
    assert {item.frame for item in stored[1:]} == {MAV_FRAME_GLOBAL_RELATIVE_ALT}
    assert stored[0].command == mission.items[0].command


def test_an_independent_client_downloads_what_the_bridge_uploaded(spawn) -> None:
    address, _ = start_sitl(spawn)
    vehicle = connected(address)
    mission = build_mission(route(12), 40.0, "rtl")
    vehicle.mission.upload_verified(mission.items)
    vehicle.close()
    theirs = independent_download(address)
    assert theirs[1:] == as_rows(mission.items)[1:]


def test_twenty_percent_loss_each_way_still_uploads_and_verifies(spawn) -> None:
    address, _ = start_sitl(spawn, "--loss", "0.2", "--seed", "7")
    vehicle = connected(address)
    mission = build_mission(route(60), 30.0)
    upload, verify = vehicle.mission.upload_verified(mission.items, attempts=3)
    assert upload.retransmissions > 0 and verify.retransmissions > 0  # loss really happened
    assert upload.items == len(mission.items)
    vehicle.close()


def test_reboot_mid_upload_is_recovered_by_starting_over(spawn) -> None:
    address, _ = start_sitl(spawn, "--reboot-after-items", "10")
    vehicle = connected(address)
    mission = build_mission(route(40), 30.0)
    vehicle.mission.upload_verified(mission.items, attempts=3)
    assert any("attempt 1/3 failed" in line for line in vehicle.logs), vehicle.logs
    stored, _ = vehicle.mission.download()
    vehicle.close()
    assert as_rows(stored)[1:] == as_rows(mission.items)[1:]


def test_signed_vehicle_rejects_an_unsigned_uploader_and_accepts_a_signed_one(spawn) -> None:
    address, _ = start_sitl(spawn, "--signing-key", KEY_HEX)
    mission = build_mission(route(5), 30.0)
    unsigned = connected(address, timing=Timing(message_timeout=0.3, retries=2))
    with pytest.raises(MissionTimeout, match="MISSION_COUNT"):
        unsigned.mission.upload_verified(mission.items, attempts=1)
    unsigned.pump(0.5)
    assert any("unsigned" in text.lower() for text in unsigned.telemetry.statustext), \
        list(unsigned.telemetry.statustext)
    unsigned.close()
    signed = connected(address, signing_key=bytes.fromhex(KEY_HEX))
    upload, _ = signed.mission.upload_verified(mission.items)
    assert upload.retransmissions == 0
    signed.close()


def test_vehicle_errors_are_reported_by_their_mav_mission_result_name(spawn) -> None:
    address, _ = start_sitl(spawn, "--max-items", "8")
    vehicle = connected(address)
    with pytest.raises(MissionRejected, match="MAV_MISSION_NO_SPACE") as too_long:
        vehicle.mission.upload(build_mission(route(20), 30.0).items)
    assert not too_long.value.retryable
    bad = build_mission(route(2), 30.0).items
    bad[2] = MissionItem(2, 31999, x=bad[2].x, y=bad[2].y, z=30.0)  # no such command
    with pytest.raises(MissionRejected, match=r"item 2 \(MAV_CMD\(31999\), command 31999, "
                       r"frame 6\): vehicle answered MAV_MISSION_UNSUPPORTED"):
        vehicle.mission.upload(bad)
    vehicle.close()


def test_a_slow_link_stretches_the_timeouts_instead_of_resending(spawn) -> None:
    """300 ms each way: a round trip of 0.6 s is longer than the spec's 250 ms per item, so a
    fixed item timeout would resend every item; the measured round trip sets it instead."""
    address, _ = start_sitl(spawn, "--delay", "300", "--item-timeout", "1.0")
    vehicle = connected(address)
    mission = build_mission(route(20), 30.0)
    upload, verify = vehicle.mission.upload_verified(mission.items, attempts=1)
    vehicle.close()
    assert upload.items == len(mission.items)
    # the first exchanges have no estimate yet (the spec's defaults): a few resends at most
    assert upload.retransmissions + verify.retransmissions <= 4, (upload, verify)


def test_clear_and_set_current(spawn) -> None:
    address, _ = start_sitl(spawn)
    vehicle = connected(address)
    mission = build_mission(route(4), 30.0)
    vehicle.mission.upload_verified(mission.items)
    vehicle.mission.set_current(3)
    assert vehicle.telemetry.mission_current == 3
    vehicle.mission.clear()
    stored, _ = vehicle.mission.download()
    vehicle.close()
    assert len(stored) <= 1  # at most the home item remains


def scripted_vehicle(port: int, order: list[tuple[int, str]], received: dict, stop) -> None:
    """A vehicle that requests upload items in a fixed odd order (out of order, repeated,
    both request messages): no simulator does this, so the test scripts it over real UDP."""
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1,
                                      source_component=1)
    queue: list[tuple[int, str]] = []
    last_heartbeat = 0.0

    def request_next() -> None:
        if not queue:
            conn.mav.mission_ack_send(255, 190, mavutil.mavlink.MAV_MISSION_ACCEPTED)
            return
        seq, kind = queue.pop(0)
        send = conn.mav.mission_request_send if kind == "old" else conn.mav.mission_request_int_send
        send(255, 190, seq)

    try:
        while not stop.is_set():
            if time.monotonic() - last_heartbeat > 0.2:
                conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR,
                                        mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0)
                last_heartbeat = time.monotonic()
            msg = conn.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_COUNT":
                queue[:] = list(order)
                request_next()
            elif msg.get_type() == "MISSION_ITEM_INT":
                received.setdefault(msg.seq, []).append((msg.x, msg.y))
                request_next()
    finally:
        conn.close()


def test_out_of_order_and_repeated_requests_are_answered(spawn) -> None:
    import threading

    port = free_udp_port()
    order = [(0, "int"), (2, "old"), (1, "int"), (1, "old"), (4, "int"), (3, "old"),
             (3, "int"), (5, "old")]
    received: dict[int, list] = {}
    stop = threading.Event()
    peer = threading.Thread(target=scripted_vehicle, args=(port, order, received, stop),
                            daemon=True)
    peer.start()
    try:
        vehicle = connected(f"udpout:127.0.0.1:{port}")
        mission = build_mission(route(3), 30.0)
        report = vehicle.mission.upload(mission.items)
        vehicle.close()
    finally:
        stop.set()
        peer.join(5)
    assert report.request_kinds == {"MISSION_REQUEST", "MISSION_REQUEST_INT"}
    assert report.duplicate_requests == 4  # 1 after 2, 1 again, 3 after 4, 3 again
    assert sorted(received) == list(range(6))
    assert all(pos == (mission.items[seq].x, mission.items[seq].y)
               for seq, answers in received.items() for pos in answers)
    assert len(received[1]) == 2 and len(received[3]) == 2


def test_duplicated_packets_are_harmless(spawn) -> None:
    address, _ = start_sitl(spawn, "--duplicate", "0.5", "--seed", "2")
    vehicle = connected(address)
    mission = build_mission(route(40), 30.0)
    upload, _ = vehicle.mission.upload_verified(mission.items, attempts=1)
    assert upload.duplicate_requests > 0
    vehicle.close()
