"""drone-sitl as its own process over real UDP on 127.0.0.1, driven by a minimal pymavlink GCS
written here from the MAVLink spec (not the bridge's client), so the simulator is checked against
the protocol rather than against the code that uses it."""
from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import math  # noqa: E402
import signal  # noqa: E402
import socket  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
from pymavlink import mavutil, mavwp  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

SITL = str(Path(sys.executable).with_name("drone-sitl"))
HOME = (47.397742, 8.545594, 488.0)
HOME_ARG = ",".join(map(str, HOME))
KEY = bytes(range(32))
GUIDED, AUTO, RTL, LAND = 4, 3, 6, 9
TIMEOUT = 20.0  # generous deadlines for a loaded 2-core machine; never asserted as durations


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def offset(north: float, east: float) -> tuple[int, int]:
    """degE7 of a point `north`, `east` metres from HOME (small-offset sphere; fine for tests)."""
    lat = HOME[0] + north / 111_320.0
    lon = HOME[1] + east / (111_320.0 * math.cos(math.radians(HOME[0])))
    return round(lat * 1e7), round(lon * 1e7)


def item(seq: int, command: int, x: int = 0, y: int = 0, z: float = 0.0,
         frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, param1: float = 0.0) -> dict:
    return dict(seq=seq, frame=frame, command=command, current=0, autocontinue=1,
                param1=param1, param2=0.0, param3=0.0, param4=0.0, x=x, y=y, z=z)


def square_mission() -> list[dict]:
    """Home placeholder, takeoff to 10 m, three waypoints 40-60 m apart, land at the last."""
    wps = [offset(40, 0), offset(40, 40), offset(0, 40)]
    return ([item(0, mavlink.MAV_CMD_NAV_WAYPOINT, *offset(0, 0), frame=mavlink.MAV_FRAME_GLOBAL),
             item(1, mavlink.MAV_CMD_NAV_TAKEOFF, z=10.0)]
            + [item(2 + i, mavlink.MAV_CMD_NAV_WAYPOINT, *wp, z=10.0) for i, wp in enumerate(wps)]
            + [item(5, mavlink.MAV_CMD_NAV_LAND, *wps[-1])])


class Gcs:
    """A minimal ground station: just enough of the MAVLink protocols to test the SITL."""

    def __init__(self, port: int, key: bytes | None = None, sysid: int = 255,
                 kind: str = "udpout"):
        self.port = port
        self.conn = mavutil.mavlink_connection(f"{kind}:127.0.0.1:{port}", source_system=sysid,
                                               source_component=190, dialect="ardupilotmega")
        if key is not None:
            # sign what we send; read everything (a forger's key fails the SITL's signatures)
            self.conn.setup_signing(key, sign_outgoing=True,
                                    allow_unsigned_callback=lambda mav, msg_id: True)
        self.texts: list[str] = []
        self.seen: list = []

    @property
    def mav(self):
        return self.conn.mav

    def recv(self, types, timeout: float = TIMEOUT, condition=None):
        """The next message of one of `types` satisfying `condition`, or None at the deadline."""
        types = [types] if isinstance(types, str) else list(types)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.1)
            if msg is None:
                continue
            if getattr(msg, "target_system", 0) not in (0, self.mav.srcSystem):
                continue  # a reply to another ground station
            self.seen.append(msg)
            if msg.get_type() == "STATUSTEXT":
                self.texts.append(msg.text)
            if msg.get_type() in types and (condition is None or condition(msg)):
                return msg
        return None

    def expect(self, types, timeout: float = TIMEOUT, condition=None, what: str = ""):
        msg = self.recv(types, timeout, condition)
        if msg is None:
            pytest.fail(f"no {what or types} within {timeout:.0f} s; texts: {self.texts}")
        return msg

    def connect(self) -> None:
        """Heartbeat until the SITL (which answers the last sender) sends one back."""
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if self.recv("HEARTBEAT", timeout=0.5) is not None:
                return
        pytest.fail("the SITL never sent a HEARTBEAT")

    def command(self, command: int, *params: float, tries: int = 5) -> int:
        """COMMAND_LONG with retries; the COMMAND_ACK result."""
        params = list(params) + [0.0] * (7 - len(params))
        for attempt in range(tries):
            self.mav.command_long_send(1, 1, command, attempt, *params)
            ack = self.recv("COMMAND_ACK", timeout=1.0, condition=lambda m: m.command == command)
            if ack is not None:
                return ack.result
        pytest.fail(f"no COMMAND_ACK for command {command}")

    def set_mode(self, mode: int) -> int:
        return self.command(mavlink.MAV_CMD_DO_SET_MODE,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    def wait_position(self) -> None:
        self.expect("GPS_RAW_INT", condition=lambda m: m.fix_type >= 3, what="a 3D fix")

    def upload(self, items: list[dict], use_float: bool = False) -> tuple[int, set[str]]:
        """Upload answering whichever request style arrives; (MISSION_ACK type, request types).
        On the spec's 1.5 s timeout re-sends MISSION_COUNT (no request yet) or the last item
        (its final ack may be lost)."""
        requests: set[str] = set()
        last = None
        self.mav.mission_count_send(1, 1, len(items))
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            msg = self.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], timeout=1.5)
            if msg is None:
                if last is None:
                    self.mav.mission_count_send(1, 1, len(items))
                else:
                    self.send_item(items[last], use_float)
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == mavlink.MAV_MISSION_INVALID_SEQUENCE:
                    continue  # ArduPilot's answer to a duplicate: not fatal
                return msg.type, requests
            requests.add(msg.get_type())
            last = msg.seq
            self.send_item(items[msg.seq], use_float)
        pytest.fail("upload did not finish")

    def send_item(self, it: dict, use_float: bool = False) -> None:
        if use_float:
            fields = dict(it, x=it["x"] / 1e7, y=it["y"] / 1e7,
                          frame={mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT:
                                 mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL}.get(
                              it["frame"], it["frame"]))
            self.mav.mission_item_send(1, 1, **fields)
        else:
            self.mav.mission_item_int_send(1, 1, **it)

    def download(self, use_int: bool = True) -> list:
        """MISSION_REQUEST_LIST, then each item, with re-requests; the items received."""
        count = None
        for _ in range(5):
            self.mav.mission_request_list_send(1, 1)
            msg = self.recv("MISSION_COUNT", timeout=1.5)
            if msg is not None:
                count = msg.count
                break
        assert count is not None, "no MISSION_COUNT"
        items = []
        reply = "MISSION_ITEM_INT" if use_int else "MISSION_ITEM"
        while len(items) < count:
            seq = len(items)
            request = (self.mav.mission_request_int_send if use_int
                       else self.mav.mission_request_send)
            request(1, 1, seq)
            msg = self.recv(reply, timeout=1.0, condition=lambda m: m.seq == seq)
            if msg is not None:
                items.append(msg)
        self.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED)
        return items


@pytest.fixture
def sitl(spawn):
    """Start drone-sitl with extra flags on a fresh port; returns (process, port)."""
    def start(*flags: str):
        port = free_udp_port()
        proc = spawn(SITL, "--address", f"udpin:127.0.0.1:{port}", "--home", HOME_ARG, *flags,
                     name="drone-sitl")
        return proc, port
    return start


def connected(sitl, *flags: str, key: bytes | None = None) -> tuple[object, Gcs]:
    proc, port = sitl(*flags)
    gcs = Gcs(port, key)
    gcs.connect()
    return proc, gcs


# ----- telemetry -----
def test_heartbeat_and_position_arrive(sitl):
    _, gcs = connected(sitl, "--speedup", "100")
    hb = gcs.expect("HEARTBEAT")
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_QUADROTOR,
                                       mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert mavutil.mode_string_v10(hb) == "STABILIZE"
    pos = gcs.expect("GLOBAL_POSITION_INT")
    assert abs(pos.lat / 1e7 - HOME[0]) < 1e-6 and abs(pos.lon / 1e7 - HOME[1]) < 1e-6
    assert abs(pos.alt / 1000 - HOME[2]) < 0.01 and pos.relative_alt == 0
    home = gcs.expect("HOME_POSITION")
    assert (home.latitude, home.longitude) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7))
    assert gcs.expect("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    assert gcs.expect("SYS_STATUS").battery_remaining >= 99  # idle avionics draw a little
    for kind in ("ATTITUDE", "LOCAL_POSITION_NED", "MISSION_CURRENT"):
        gcs.expect(kind)


def test_arm_refused_before_position(sitl):
    _, gcs = connected(sitl, "--gps-delay", "100000")
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == \
        mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    gcs.expect("STATUSTEXT", condition=lambda m: "Need 3D Fix" in m.text)
    assert gcs.expect("GPS_RAW_INT").fix_type < mavlink.GPS_FIX_TYPE_3D_FIX
    assert gcs.set_mode(GUIDED) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED


def test_commands_refused_with_a_reason(sitl):
    _, gcs = connected(sitl, "--speedup", "20")
    gcs.wait_position()
    assert gcs.set_mode(AUTO) == mavlink.MAV_RESULT_DENIED  # no mission
    gcs.expect("STATUSTEXT", condition=lambda m: "no mission" in m.text)
    assert gcs.set_mode(GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[0] * 6, 10) == mavlink.MAV_RESULT_DENIED
    gcs.expect("STATUSTEXT", condition=lambda m: "arm motors first" in m.text)
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_MISSION_START) == mavlink.MAV_RESULT_DENIED
    assert gcs.command(42424) == mavlink.MAV_RESULT_UNSUPPORTED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.upload(square_mission())[0] == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.set_mode(AUTO) == mavlink.MAV_RESULT_ACCEPTED  # disarmed on the ground: allowed
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_DENIED
    gcs.expect("STATUSTEXT", condition=lambda m: "Mode not armable" in m.text)
    no_takeoff = [item(0, mavlink.MAV_CMD_NAV_WAYPOINT),
                  item(1, mavlink.MAV_CMD_NAV_WAYPOINT, *offset(30, 0), z=10)]
    assert gcs.upload(no_takeoff)[0] == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.set_mode(GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_MISSION_START) == mavlink.MAV_RESULT_DENIED
    gcs.expect("STATUSTEXT", condition=lambda m: "Missing Takeoff Cmd" in m.text)


def test_command_int_set_current_and_message_interval(sitl):
    _, gcs = connected(sitl, "--speedup", "40")
    mission = square_mission()
    assert gcs.upload(mission)[0] == mavlink.MAV_MISSION_ACCEPTED
    gcs.mav.mission_set_current_send(1, 1, 3)
    assert gcs.expect("MISSION_CURRENT", condition=lambda m: m.seq == 3).total == 5
    gcs.wait_position()
    gcs.set_mode(GUIDED)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.mav.command_int_send(1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                             mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0, 8.0)
    ack = gcs.expect("COMMAND_ACK", condition=lambda m: m.command == mavlink.MAV_CMD_NAV_TAKEOFF)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.expect("GLOBAL_POSITION_INT", condition=lambda m: m.relative_alt > 7_500)
    assert gcs.set_mode(AUTO) == mavlink.MAV_RESULT_ACCEPTED  # flying: the mission goes on at 3
    assert gcs.expect("MISSION_ITEM_REACHED").seq == 3
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                       mavlink.MAVLINK_MSG_ID_ATTITUDE, -1) == mavlink.MAV_RESULT_ACCEPTED
    gcs.expect("HEARTBEAT")
    gcs.seen.clear()
    gcs.expect("HEARTBEAT")
    assert not [m for m in gcs.seen if m.get_type() == "ATTITUDE"]


# ----- mission protocol -----
@pytest.mark.parametrize("style, request_type", [("ardupilot", "MISSION_REQUEST"),
                                                 ("px4", "MISSION_REQUEST_INT")])
def test_upload_in_both_request_styles_and_download(sitl, style, request_type):
    _, gcs = connected(sitl, "--request-style", style)
    mission = square_mission()
    result, requests = gcs.upload(mission, use_float=style == "ardupilot")
    assert result == mavlink.MAV_MISSION_ACCEPTED
    assert requests == {request_type}
    got = gcs.download()
    tolerance = 50 if style == "ardupilot" else 0  # MISSION_ITEM carries float32 degrees
    assert len(got) == len(mission)
    assert (got[0].x, got[0].y, got[0].z) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7), HOME[2])
    for sent, received in zip(mission[1:], got[1:]):
        assert (received.command, received.z) == (sent["command"], pytest.approx(sent["z"]))
        assert abs(received.x - sent["x"]) <= tolerance
        assert abs(received.y - sent["y"]) <= tolerance
    floats = gcs.download(use_int=False)  # the deprecated request gets MISSION_ITEM, in degrees
    assert [m.get_type() for m in floats] == ["MISSION_ITEM"] * len(mission)
    assert floats[2].x == pytest.approx(mission[2]["x"] / 1e7, abs=1e-6)


def test_upload_errors_get_the_right_ack_codes(sitl):
    _, gcs = connected(sitl, "--max-items", "50", "--upload-timeout", "2")
    acks = lambda: gcs.expect("MISSION_ACK").type  # noqa: E731
    # an item out of sequence is answered, and the transfer goes on (ArduPilot)
    gcs.mav.mission_count_send(1, 1, 2)
    first = gcs.expect(["MISSION_REQUEST", "MISSION_REQUEST_INT"])
    assert first.seq == 0
    gcs.send_item(item(1, mavlink.MAV_CMD_NAV_TAKEOFF, z=5))
    assert acks() == mavlink.MAV_MISSION_INVALID_SEQUENCE
    gcs.send_item(item(0, mavlink.MAV_CMD_NAV_WAYPOINT))
    assert gcs.expect(["MISSION_REQUEST", "MISSION_REQUEST_INT"],
                      condition=lambda m: m.seq == 1).seq == 1
    # an unsupported frame ends the transfer
    gcs.send_item(item(1, mavlink.MAV_CMD_NAV_WAYPOINT, frame=mavlink.MAV_FRAME_LOCAL_NED))
    assert acks() == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    mission = [item(0, mavlink.MAV_CMD_NAV_WAYPOINT), item(1, mavlink.MAV_CMD_NAV_LOITER_TURNS)]
    assert gcs.upload(mission)[0] == mavlink.MAV_MISSION_UNSUPPORTED
    nan = float("nan")
    broken = [item(0, mavlink.MAV_CMD_NAV_WAYPOINT), dict(item(1, mavlink.MAV_CMD_NAV_WAYPOINT),
                                                          x=nan, y=nan, z=10.0)]
    assert gcs.upload(broken, use_float=True)[0] == mavlink.MAV_MISSION_INVALID_PARAM5_X
    assert gcs.command(mavlink.MAV_CMD_MISSION_START, nan) == mavlink.MAV_RESULT_DENIED
    gcs.mav.mission_count_send(1, 1, 3, mavlink.MAV_MISSION_TYPE_RALLY)
    assert acks() == mavlink.MAV_MISSION_UNSUPPORTED
    gcs.mav.mission_count_send(1, 1, 51)
    assert acks() == mavlink.MAV_MISSION_NO_SPACE
    # a second GCS may not upload while the first is uploading
    gcs.mav.mission_count_send(1, 1, 3)
    gcs.expect(["MISSION_REQUEST", "MISSION_REQUEST_INT"])
    other = Gcs(gcs.port, sysid=200)
    other.mav.mission_count_send(1, 1, 2)
    assert other.expect("MISSION_ACK").type == mavlink.MAV_MISSION_DENIED
    # the silent upload is cancelled; the stored mission is untouched (still empty)
    assert gcs.expect("MISSION_ACK").type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert len(gcs.download()) == 1
    # the GCS may cancel its own upload; the vehicle stops requesting and stays ready
    gcs.mav.mission_count_send(1, 1, 4)
    gcs.expect(["MISSION_REQUEST", "MISSION_REQUEST_INT"])
    gcs.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED)
    assert len(gcs.download()) == 1  # (a download would be DENIED while an upload ran)
    gcs.mav.mission_write_partial_list_send(1, 1, 1, 2)
    assert acks() == mavlink.MAV_MISSION_UNSUPPORTED
    gcs.mav.mission_clear_all_send(1, 1)
    assert acks() == mavlink.MAV_MISSION_ACCEPTED


def with_params(it: dict, **params: float) -> dict:
    return dict(it, **params)


def test_nan_params_are_refused_or_accepted_as_ardupilot_does(sitl):
    """AP_Mission::sanity_check_params: NaN is allowed only in param4 (yaw) of NAV_WAYPOINT,
    NAV_LAND and NAV_TAKEOFF; param7 is checked only on commands with a location, so MAVSDK's
    DO_CHANGE_SPEED with z = NaN is accepted."""
    _, gcs = connected(sitl)
    nan = float("nan")
    home = item(0, mavlink.MAV_CMD_NAV_WAYPOINT, *offset(0, 0), frame=mavlink.MAV_FRAME_GLOBAL)
    takeoff = item(1, mavlink.MAV_CMD_NAV_TAKEOFF, z=10.0)
    waypoint = item(2, mavlink.MAV_CMD_NAV_WAYPOINT, *offset(30, 0), z=10.0)
    speed = dict(item(3, mavlink.MAV_CMD_DO_CHANGE_SPEED, frame=mavlink.MAV_FRAME_MISSION),
                 param1=1.0, param2=4.0, param3=-1.0, z=nan)
    land = item(4, mavlink.MAV_CMD_NAV_LAND, *offset(30, 0))
    accepted = [home, with_params(takeoff, param4=nan), with_params(waypoint, param4=nan), speed,
                with_params(land, param4=nan)]
    assert gcs.upload(accepted)[0] == mavlink.MAV_MISSION_ACCEPTED
    refused = {mavlink.MAV_MISSION_INVALID_PARAM1: [home, with_params(takeoff, param1=nan)],
               mavlink.MAV_MISSION_INVALID_PARAM2: [home, takeoff, with_params(waypoint,
                                                                               param2=nan)],
               mavlink.MAV_MISSION_INVALID_PARAM3: [home, takeoff, waypoint, speed,
                                                    with_params(land, param3=nan)],
               mavlink.MAV_MISSION_INVALID_PARAM4: [home, takeoff, waypoint,
                                                    with_params(speed, param4=nan)],
               mavlink.MAV_MISSION_INVALID_PARAM7: [home, takeoff, with_params(waypoint, z=nan)]}
    for result, mission in refused.items():
        assert gcs.upload(mission)[0] == result, mavlink.enums["MAV_MISSION_RESULT"][result].name
    rtl = item(2, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=mavlink.MAV_FRAME_MISSION)
    assert gcs.upload([home, takeoff, with_params(rtl, param1=float("inf"))])[0] == \
        mavlink.MAV_MISSION_INVALID_PARAM1
    assert len(gcs.download()) == len(accepted)  # a refused upload leaves the stored one


def test_independent_client_reads_the_mission_into_a_waypoint_file(sitl, tmp_path):
    """pymavlink's own mavwp.MAVWPLoader holds the downloaded mission and writes it as a QGC
    WPL 110 file; the file read back is the mission we uploaded."""
    _, gcs = connected(sitl, "--speedup", "5")
    mission = square_mission()
    assert gcs.upload(mission)[0] == mavlink.MAV_MISSION_ACCEPTED
    loader = mavwp.MAVWPLoader(target_system=1, target_component=1)
    for received in gcs.download(use_int=False):
        loader.add(received)
    path = tmp_path / "mission.waypoints"
    loader.save(str(path))
    assert path.read_text().startswith("QGC WPL 110")
    reread = mavwp.MAVWPLoader()
    assert reread.load(str(path)) == len(mission)
    for sent in mission[1:]:
        wp = reread.wp(sent["seq"])
        assert wp.command == sent["command"]
        assert wp.x == pytest.approx(sent["x"] / 1e7, abs=1e-6)
        assert wp.y == pytest.approx(sent["y"] / 1e7, abs=1e-6)


# ----- flight -----
def start_square_mission(gcs) -> list:
    """Upload the square mission, then GUIDED, arm and MISSION_START, as a GCS does."""
    mission = square_mission()
    assert gcs.upload(mission)[0] == mavlink.MAV_MISSION_ACCEPTED
    gcs.wait_position()
    assert gcs.set_mode(GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_MISSION_START) == mavlink.MAV_RESULT_ACCEPTED
    return mission


def test_short_mission_flies_every_item_in_order_then_lands(sitl):
    _, gcs = connected(sitl, "--speedup", "40")
    mission = start_square_mission(gcs)
    reached = []
    while len(reached) < len(mission) - 1:
        reached.append(gcs.expect("MISSION_ITEM_REACHED").seq)
    assert reached == list(range(1, len(mission)))
    hb = gcs.expect("HEARTBEAT", condition=lambda m: not m.base_mode
                    & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, what="a disarmed heartbeat")
    assert hb.custom_mode == AUTO
    pos = gcs.expect("GLOBAL_POSITION_INT")
    assert pos.relative_alt == 0
    lat, lon = mission[-1]["x"], mission[-1]["y"]
    assert abs(pos.lat - lat) < 50 and abs(pos.lon - lon) < 50  # within ~0.5 m
    assert gcs.expect("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    current = gcs.expect("MISSION_CURRENT")
    assert (current.seq, current.mission_state) == (5, mavlink.MISSION_STATE_COMPLETE)


def test_guided_takeoff_then_rtl_lands_at_home_and_disarms(sitl):
    _, gcs = connected(sitl, "--speedup", "40")
    gcs.wait_position()
    assert gcs.set_mode(GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[0] * 6, 12) == mavlink.MAV_RESULT_ACCEPTED
    gcs.expect("GLOBAL_POSITION_INT", condition=lambda m: m.relative_alt > 11_000)
    assert gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    gcs.expect("HEARTBEAT", condition=lambda m: not m.base_mode
               & mavlink.MAV_MODE_FLAG_SAFETY_ARMED and m.custom_mode == RTL)
    pos = gcs.expect("GLOBAL_POSITION_INT")
    assert pos.relative_alt == 0 and abs(pos.lat - round(HOME[0] * 1e7)) < 20


# ----- faults -----
def lost_fraction(gcs: Gcs, messages: int = 150) -> float:
    """Fraction of the SITL's packets that never arrived, from gaps in its sequence numbers."""
    seqs = []
    while len(seqs) < messages:
        msg = gcs.expect(["HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "SYS_STATUS",
                          "GPS_RAW_INT", "LOCAL_POSITION_NED", "EXTENDED_SYS_STATE",
                          "MISSION_CURRENT", "HOME_POSITION"])
        seqs.append(msg.get_seq())
    sent = 1 + sum((b - a) % 256 for a, b in zip(seqs, seqs[1:]))
    return 1 - len(seqs) / sent


def answered_fraction(gcs: Gcs, commands: int = 60) -> float:
    """Send a burst of commands, then a sentinel command until it is acknowledged (the SITL
    answers in order, so every ack of the burst that got through has arrived by then)."""
    for i in range(commands):
        gcs.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                  mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    assert gcs.command(mavlink.MAV_CMD_GET_HOME_POSITION, tries=20) == mavlink.MAV_RESULT_ACCEPTED
    acks = [m for m in gcs.seen if m.get_type() == "COMMAND_ACK"
            and m.command == mavlink.MAV_CMD_REQUEST_MESSAGE]
    return len(acks) / commands


def test_packet_loss_flags_drop_packets_each_way(sitl):
    _, clean = connected(sitl, "--speedup", "100")
    assert lost_fraction(clean) == 0 and answered_fraction(clean) == 1
    _, lossy = connected(sitl, "--speedup", "100", "--loss-out", "0.4", "--seed", "3")
    assert 0.25 < lost_fraction(lossy) < 0.55
    _, deaf = connected(sitl, "--loss-in", "0.5", "--seed", "4")
    assert 0.25 < answered_fraction(deaf) < 0.75


def test_lossy_duplicating_slow_link_still_transfers_the_mission(sitl):
    _, gcs = connected(sitl, "--loss", "0.2", "--duplicate", "0.2", "--delay", "30",
                       "--seed", "5", "--request-style", "px4")
    mission = square_mission()
    assert gcs.upload(mission)[0] == mavlink.MAV_MISSION_ACCEPTED
    assert [m.command for m in gcs.download()[1:]] == [m["command"] for m in mission[1:]]


def test_tcp_server_address_works_and_accepts_a_new_client(sitl):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sitl("--address", f"tcpin:127.0.0.1:{port}")  # the later --address wins
    for _ in range(2):  # the second client arrives after the first has hung up
        deadline = time.monotonic() + TIMEOUT
        while True:
            try:
                gcs = Gcs(port, kind="tcp")
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail("the SITL never accepted a TCP connection")
                time.sleep(0.1)
        gcs.connect()
        assert gcs.upload(square_mission())[0] == mavlink.MAV_MISSION_ACCEPTED
        gcs.conn.close()


def test_reboot_mid_upload_forgets_it_and_comes_back(sitl):
    _, gcs = connected(sitl, "--reboot-after-items", "3")
    mission = square_mission()
    gcs.mav.mission_count_send(1, 1, len(mission))
    for _ in range(3):
        gcs.send_item(mission[gcs.expect(["MISSION_REQUEST", "MISSION_REQUEST_INT"]).seq])
    gcs.expect("STATUSTEXT", condition=lambda m: m.text.startswith("ArduCopter"),
               what="the boot banner")
    assert len(gcs.download()) == 1  # nothing half-stored
    assert gcs.upload(mission)[0] == mavlink.MAV_MISSION_ACCEPTED  # reboots only once
    assert len(gcs.download()) == len(mission)
    gcs.texts.clear()
    assert gcs.command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == mavlink.MAV_RESULT_ACCEPTED
    gcs.expect("STATUSTEXT", condition=lambda m: m.text.startswith("ArduCopter"))
    assert len(gcs.download()) == 1


def test_sigusr1_reboots_mid_mission(sitl):
    proc, gcs = connected(sitl, "--speedup", "20")
    start_square_mission(gcs)
    assert gcs.expect("MISSION_ITEM_REACHED").seq == 1
    os.kill(proc.popen.pid, signal.SIGUSR1)
    hb = gcs.expect("HEARTBEAT", condition=lambda m: m.get_seq() < 5, what="a fresh boot")
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert len(gcs.download()) == 1


# ----- failsafes -----
def test_geofence_breach_returns_home(sitl):
    _, gcs = connected(sitl, "--speedup", "40", "--geofence-radius", "25")
    mission = square_mission()
    assert gcs.upload(mission)[0] == mavlink.MAV_MISSION_ACCEPTED
    gcs.wait_position()
    gcs.set_mode(GUIDED)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.command(mavlink.MAV_CMD_MISSION_START) == mavlink.MAV_RESULT_ACCEPTED
    gcs.expect("STATUSTEXT", condition=lambda m: "Fence breached" in m.text)
    hb = gcs.expect("HEARTBEAT", condition=lambda m: not m.base_mode
                    & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb.custom_mode == RTL
    pos = gcs.expect("GLOBAL_POSITION_INT")
    assert abs(pos.lat - round(HOME[0] * 1e7)) < 20 and abs(pos.lon - round(HOME[1] * 1e7)) < 20


def test_low_battery_returns_home(sitl):
    _, gcs = connected(sitl, "--speedup", "100", "--battery-capacity", "1500")
    gcs.wait_position()
    gcs.set_mode(GUIDED)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[0] * 6, 10) == mavlink.MAV_RESULT_ACCEPTED
    gcs.expect("STATUSTEXT", condition=lambda m: "Battery 1 is low: RTL" in m.text, timeout=60)
    assert gcs.expect("SYS_STATUS").battery_remaining <= 20
    hb = gcs.expect("HEARTBEAT", condition=lambda m: not m.base_mode
                    & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, what="landing and disarming")
    assert hb.custom_mode == RTL and not any("critical" in t for t in gcs.texts)


# ----- signing -----
def test_signing_rejects_unsigned_and_accepts_signed_uploads(sitl):
    proc, port = sitl("--signing-key", KEY.hex())
    unsigned = Gcs(port)
    unsigned.connect()  # heartbeats are let through, and ours come signed
    assert unsigned.expect("HEARTBEAT").get_signed() is False  # (no key here to check with)
    unsigned.mav.mission_count_send(1, 1, 3)
    unsigned.expect("STATUSTEXT", condition=lambda m: "Rejected unsigned MISSION_COUNT" in m.text)
    assert unsigned.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT"], timeout=1) is None
    forged = Gcs(port, key=bytes(32))
    forged.connect()
    forged.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0,
                                 0, 0)
    forged.expect("STATUSTEXT", condition=lambda m: "badly signed COMMAND_LONG" in m.text)
    signed = Gcs(port, key=KEY)
    signed.connect()
    assert signed.expect("HEARTBEAT").get_signed() is True
    assert signed.upload(square_mission())[0] == mavlink.MAV_MISSION_ACCEPTED
    assert "rejected unsigned MISSION_COUNT" in proc.output()


# ----- command line -----
def test_bad_flags_and_busy_port_give_clear_errors():
    bad = subprocess.run([SITL, "--address", "udpin:8.8.8.8:14550"], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "not on the loopback interface" in bad.stderr
    bad = subprocess.run([SITL, "--loss", "1.5"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "probability must be between 0.0 and 1.0" in bad.stderr
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        busy = subprocess.run([SITL, "--address", f"udpin:127.0.0.1:{port}"],
                              capture_output=True, text=True, timeout=60)
    assert busy.returncode == 1 and "cannot open" in busy.stderr


def test_sigterm_shuts_down_cleanly(sitl):
    proc, _ = connected(sitl)
    proc.popen.send_signal(signal.SIGTERM)
    assert proc.popen.wait(timeout=TIMEOUT) == 0
    assert "shutting down" in proc.output()


# ----- parameters -----
def params_by_name(gcs: Gcs) -> dict[str, object]:
    """PARAM_REQUEST_LIST, then every PARAM_VALUE until all param_count have arrived."""
    gcs.mav.param_request_list_send(1, 1)
    seen: dict[str, object] = {}
    first = gcs.expect("PARAM_VALUE")
    seen[first.param_id] = first
    while len(seen) < first.param_count:
        msg = gcs.expect("PARAM_VALUE")
        seen[msg.param_id] = msg
    return seen


def test_parameter_protocol_with_arducopter_names_changes_the_flight(sitl):
    _, gcs = connected(sitl, "--speedup", "20", "--param", "RTL_ALT=2500")
    params = params_by_name(gcs)
    assert {"WPNAV_SPEED", "RTL_ALT", "FENCE_ENABLE", "FENCE_ACTION", "FENCE_MARGIN",
            "ARMING_CHECK", "SYSID_THISMAV"} <= set(params)
    assert params["WPNAV_SPEED"].param_value == 1000.0  # cm/s, ArduCopter's default
    assert params["RTL_ALT"].param_value == 2500.0  # set on the command line
    assert sorted(m.param_index for m in params.values()) == list(range(len(params)))
    gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 300.0, mavlink.MAV_PARAM_TYPE_REAL32)
    assert gcs.expect("PARAM_VALUE", condition=lambda m: m.param_id == "WPNAV_SPEED"
                      ).param_value == 300.0
    gcs.mav.param_request_read_send(1, 1, b"FENCE_ACTION", -1)
    assert gcs.expect("PARAM_VALUE", condition=lambda m: m.param_id == "FENCE_ACTION"
                      ).param_value == 1.0
    start_square_mission(gcs)  # 3 m/s now, not the 10 m/s default
    fastest = 0.0
    while (msg := gcs.expect(["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED"])).get_type() \
            != "MISSION_ITEM_REACHED" or msg.seq < 3:
        if msg.get_type() == "GLOBAL_POSITION_INT":
            fastest = max(fastest, math.hypot(msg.vx, msg.vy) / 100)
    assert 2.5 < fastest <= 3.05


def test_ignored_message_types_are_logged_once_and_help_names_every_address(sitl):
    proc, gcs = connected(sitl)
    for _ in range(3):
        gcs.mav.system_time_send(0, 0)
        gcs.mav.request_data_stream_send(1, 1, 0, 4, 1)
    gcs.command(mavlink.MAV_CMD_GET_HOME_POSITION)  # answered in order: the rest has arrived
    log = proc.output()
    assert log.count("ignoring SYSTEM_TIME messages") == 1
    assert log.count("ignoring REQUEST_DATA_STREAM messages") == 1
    shown = subprocess.run([SITL, "--help"], capture_output=True, text=True, timeout=60).stdout
    for form in ("udpin:HOST:PORT", "udpout:HOST:PORT", "tcpin:HOST:PORT", "tcp:HOST:PORT",
                 "wait_heartbeat()"):
        assert form in " ".join(shown.split()), form


def test_a_listening_pymavlink_user_gets_heartbeats_from_udpout(sitl):
    """The usual pymavlink start, udpin: + wait_heartbeat(), against `--address udpout:`."""
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    try:
        sitl("--address", f"udpout:127.0.0.1:{port}")
        heartbeat = conn.wait_heartbeat(timeout=TIMEOUT)
        assert heartbeat is not None and conn.target_system == 1
        conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0,
                                   0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=TIMEOUT)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    finally:
        conn.close()


# ----- fences -----
def square(north: float, east: float, half: float) -> list[tuple[int, int]]:
    return [offset(north - half, east - half), offset(north - half, east + half),
            offset(north + half, east + half), offset(north + half, east - half)]


def fence_upload(gcs: Gcs, items: list[dict]) -> int:
    """Upload a MAV_MISSION_TYPE_FENCE list answering each request; the final ack."""
    gcs.mav.mission_count_send(1, 1, len(items), mavlink.MAV_MISSION_TYPE_FENCE)
    while True:
        msg = gcs.expect(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"])
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        gcs.mav.mission_item_int_send(1, 1, **items[msg.seq],
                                      mission_type=mavlink.MAV_MISSION_TYPE_FENCE)


def exclusion_zone(north: float, east: float, half: float) -> list[dict]:
    vertex = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    return [dict(item(n, vertex, x, y, frame=mavlink.MAV_FRAME_GLOBAL), param1=4.0)
            for n, (x, y) in enumerate(square(north, east, half))]


def test_a_fence_is_stored_read_back_and_stops_a_flight_into_the_zone(sitl):
    """An exclusion square on the second leg, FENCE_ACTION 4 (brake): the vehicle stops at
    the zone's edge, says so, and SYS_STATUS turns the geofence unhealthy."""
    _, gcs = connected(sitl, "--speedup", "20", "--param", "FENCE_ACTION=4")
    zone = exclusion_zone(40, 20, 8)  # across the leg from (40, 0) to (40, 40)
    assert fence_upload(gcs, zone) == mavlink.MAV_MISSION_ACCEPTED
    gcs.mav.mission_request_list_send(1, 1, mavlink.MAV_MISSION_TYPE_FENCE)
    count = gcs.expect("MISSION_COUNT", condition=lambda m: m.mission_type ==
                       mavlink.MAV_MISSION_TYPE_FENCE).count
    back = []
    for seq in range(count):
        gcs.mav.mission_request_int_send(1, 1, seq, mavlink.MAV_MISSION_TYPE_FENCE)
        back.append(gcs.expect("MISSION_ITEM_INT", condition=lambda m, s=seq: m.seq == s))
    assert [(m.command, m.x, m.y, m.param1) for m in back] == \
        [(z["command"], z["x"], z["y"], 4.0) for z in zone]
    fence = mavlink.MAV_SYS_STATUS_GEOFENCE
    status = gcs.expect("SYS_STATUS")
    assert status.onboard_control_sensors_present & fence
    assert not status.onboard_control_sensors_enabled & fence
    assert status.onboard_control_sensors_health & fence  # no false breach before enabling
    assert gcs.command(mavlink.MAV_CMD_DO_FENCE_ENABLE, 1) == mavlink.MAV_RESULT_ACCEPTED
    start_square_mission(gcs)
    gcs.expect("STATUSTEXT", condition=lambda m: "Fence breached: polygon exclusion" in m.text
               and "BRAKE" in m.text, what="the breach")
    hb = gcs.expect("HEARTBEAT", condition=lambda m: m.custom_mode == 17, what="BRAKE mode")
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    gcs.expect("SYS_STATUS", condition=lambda m: m.onboard_control_sensors_enabled & fence
               and not m.onboard_control_sensors_health & fence, what="an unhealthy fence")
    stopped = [gcs.expect("GLOBAL_POSITION_INT") for _ in range(20)][-1]
    assert math.hypot(stopped.vx, stopped.vy) < 20  # cm/s: braked to a hover
    east = (stopped.lon - round(HOME[1] * 1e7)) / 1e7 * 111_320 * math.cos(
        math.radians(HOME[0]))
    assert east < 20  # short of the zone's far side: it never crossed
