"""One MAVLink vehicle: connection, heartbeat watch with reconnect, reboot detection, commands,
telemetry, and the flight sequence each autopilot expects from a GCS (ArduCopter: GUIDED, arm,
takeoff, AUTO; PX4: arm, AUTO.MISSION).

Every wait has a deadline and ends in a clear exception (LinkLost, CommandRefused,
FlightTimeout, VehicleRebooted, SigningRejected), so callers never hang. Telemetry is parsed by
a pymavlink message hook, so it stays fresh while the mission protocol (which reads the same
connection) is running. A flight sequence that fails with the vehicle armed on the ground
disarms it and says so.
"""
from __future__ import annotations

import collections
import math
import os
import time
from pathlib import Path
from dataclasses import dataclass, field
from typing import Callable

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from drone_bridge.autopilot import ARDUPILOT, Autopilot, autopilot_of  # noqa: E402
from drone_bridge.mission import Loop, Mission  # noqa: E402
from drone_bridge.mission_protocol import (MISSION_TYPE_FENCE, MissionClient,  # noqa: E402
                                           MissionError, RttEstimator, Timing)

mavlink = mavutil.mavlink
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER
_NOT_READY = {mavlink.MAV_RESULT_TEMPORARILY_REJECTED, mavlink.MAV_RESULT_FAILED,
              mavlink.MAV_RESULT_DENIED}
COMMAND_MIN_RETRANSMIT = 0.2  # s: commands are resent no faster than this, however fast the link
ALL_SENDS_LOST = 1e-4  # the chance, on a lossy link, that every send of a request is lost
MAX_SENDS = 20  # a request is sent at most this often, however lossy the link
BOOT_TIME_SLACK_MS = 1000  # a boot clock this far behind its last reading means a restart
BOOT_MODES = {"STABILIZE", "MANUAL"}  # what ArduCopter and PX4 come up in
_TIMED_MESSAGES = ("ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME", "LOCAL_POSITION_NED")


def sends_needed(loss: float, minimum: int) -> int:
    """How often to send a request so that, when each send is lost with probability `loss`,
    all of them are lost with probability at most ALL_SENDS_LOST: at least `minimum`, at most
    MAX_SENDS. At 40% loss each way six sends all fail once in 244 requests, eleven once in
    24,000."""
    if loss <= 0.0:
        return minimum
    if loss >= 1.0:
        return max(minimum, MAX_SENDS)
    return max(minimum, min(MAX_SENDS, math.ceil(math.log(ALL_SENDS_LOST) / math.log(loss))))


class VehicleError(RuntimeError):
    """Base of the vehicle's failures; each message says what and why."""


class LinkLost(VehicleError):
    """No heartbeat from the vehicle within the heartbeat timeout."""


class SigningRejected(LinkLost):
    """Traffic arrived but failed the MAVLink 2 signature check (wrong or missing key)."""


class CommandRefused(VehicleError):
    """A COMMAND_ACK other than ACCEPTED (with the vehicle's latest STATUSTEXT as the reason)."""


class MissionStopped(VehicleError):
    """The vehicle disarmed (landed, failsafe, reboot) before the mission was done."""


class VehicleRebooted(VehicleError):
    """The vehicle restarted (boot clock went back, or its mode reset to the boot mode)."""


class Interrupted(VehicleError):
    """A ground-station request (abort, return home, shutdown) stopped the sequence."""


class FlightTimeout(VehicleError):
    """The vehicle did not reach a state (position, armed, altitude, mode) in time."""


def command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry else f"MAV_CMD({command})"


def result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry else f"MAV_RESULT({result})"


def read_signing_key(path: str) -> bytes | None:
    """The signing key in a file (64 hex digits, or the 32 bytes themselves); None for ''.
    ValueError says what is wrong (never the key)."""
    if not path:
        return None
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"signing key file {path!r}: {exc.strerror}") from None
    if len(raw) == 32:
        return raw
    try:
        key = bytes.fromhex(raw.decode("ascii").strip())
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != 32:
        raise ValueError(f"signing key file {path!r} must hold 64 hex digits or 32 bytes")
    return key


@dataclass
class Telemetry:
    """The vehicle state the bridge reports; None until the vehicle has said it."""

    lat: float | None = None
    lon: float | None = None
    alt_amsl: float | None = None
    alt_rel: float | None = None
    alt_ellipsoid: float | None = None  # GPS_RAW_INT alt_ellipsoid (WGS 84), when reported
    h_acc: float | None = None  # GPS_RAW_INT horizontal / vertical accuracy (1 sigma), m
    v_acc: float | None = None
    eph: float | None = None  # GPS_RAW_INT HDOP / VDOP
    epv: float | None = None
    heading: float | None = None
    fix_type: int = 0
    mode: str = "UNKNOWN"
    armed: bool = False
    landed_state: int | None = None
    battery_remaining: int | None = None
    home: tuple[float, float, float] | None = None
    mission_current: int | None = None
    reached: list[int] = field(default_factory=list)  # first time each item was reached
    laps_done: int = 0  # laps of a looping mission completed
    statustext: collections.deque = field(default_factory=lambda: collections.deque(maxlen=20))
    last_heard: float = 0.0  # monotonic seconds of the latest message from the vehicle
    heartbeat_at: float = 0.0  # monotonic seconds of the latest autopilot HEARTBEAT
    boot_ms: int | None = None  # the vehicle's latest time since boot (time_boot_ms)

    @property
    def has_position(self) -> bool:
        return self.lat is not None and (self.lat, self.lon) != (0.0, 0.0)

    @property
    def on_ground(self) -> bool:
        if self.landed_state is not None:
            return self.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
        return not self.armed


class Vehicle:
    """A MAVLink connection to one autopilot, as a ground station (system 255)."""

    def __init__(self, address: str, *, heartbeat_timeout: float = 3.0,
                 command_timeout: float = 1.5, command_retries: int = 5,
                 timing: Timing = Timing(), signing_key: bytes | None = None,
                 log: Callable[[str], None] | None = None):
        self.address = address
        self.heartbeat_timeout = heartbeat_timeout
        self.command_timeout = command_timeout
        self.command_retries = command_retries
        self.timing = timing
        self.signing_key = signing_key
        self.log = log or (lambda text: None)
        self.conn: mavutil.mavfile | None = None
        self.target_system = 0
        self.target_component = 0
        self.autopilot: Autopilot = ARDUPILOT  # until a heartbeat says which
        self.telemetry = Telemetry()
        self.connections = 0  # links established so far (reconnects = connections - 1)
        self.reboots = 0  # restarts of the vehicle seen
        self.reboot_reason: str | None = None  # why the latest one was recognised
        self._expected_mode: str | None = None  # the mode we last set, for the mode-reset check
        self._expected_mode_seen = False  # a heartbeat has shown it since
        self._interrupt: str | None = None  # set from another thread to stop a sequence
        self._last_gcs_heartbeat = 0.0
        self._progress_last_seq: int | None = None  # set while a mission is being flown
        self._loop: Loop | None = None  # the lap of the looping mission being flown
        self._lap_open = False  # flying a lap whose end has not been counted
        self._disarmed_at: float | None = None  # when a flown mission's vehicle disarmed
        self._first_flown_seq = 1  # the first item of the tracked mission the vehicle flies
        self._reboots_at_start = 0  # self.reboots when the tracked mission started
        self.mission: MissionClient | None = None  # once connected
        self.fence: MissionClient | None = None
        self.rtt = RttEstimator()  # of this link, shared by commands and mission transfers

    # ---- connection ----
    @property
    def link_up(self) -> bool:
        """Heard from the vehicle within the heartbeat timeout: a heartbeat, or any other
        message (on a lossy link two lost 1 Hz heartbeats alone would read as a dead link)."""
        return (self.conn is not None and time.monotonic() - self.telemetry.last_heard
                < self.heartbeat_timeout)

    def connect(self, timeout: float) -> None:
        """Open (or reopen, after a heartbeat timeout: the vehicle may have rebooted) the
        connection and wait for an autopilot's heartbeat; LinkLost after `timeout`, which says
        when traffic came but failed the signature check."""
        self.close()
        deadline = time.monotonic() + timeout
        while self.conn is None:
            try:
                self.conn = mavutil.mavlink_connection(
                    self.address, source_system=GCS_SYSTEM_ID,
                    source_component=GCS_COMPONENT_ID, autoreconnect=True, retries=0)
            except OSError as exc:  # e.g. TCP refused: the autopilot may still be booting
                if time.monotonic() + 0.5 > deadline:
                    raise LinkLost(f"cannot open {self.address}: {exc}") from None
                time.sleep(0.5)
        if self.signing_key is not None:
            # Count what fails the check (reject_count) instead of dropping it unseen.
            self.conn.setup_signing(self.signing_key, sign_outgoing=True,
                                    allow_unsigned_callback=lambda mav, msg_id: False)
        self.conn.message_hooks.append(self._on_message)
        while time.monotonic() < deadline:
            self._send_gcs_heartbeat(force=True)
            msg = self.conn.recv_match(type="HEARTBEAT", blocking=True,
                                       timeout=min(1.0, max(0.01, deadline - time.monotonic())))
            if msg is not None and self._is_autopilot(msg):
                self.target_system, self.target_component = (msg.get_srcSystem(),
                                                             msg.get_srcComponent())
                self.autopilot = autopilot_of(msg)
                self.telemetry.mode = self.autopilot.mode_name(msg.custom_mode)
                self.rtt = RttEstimator()
                clients = dict(target_system=self.target_system,
                               target_component=self.target_component, timing=self.timing,
                               log=self.log, rtt=self.rtt,
                               last_heard=lambda: self.telemetry.last_heard)
                self.mission = MissionClient(self.conn, **clients,
                                             home_is_item_0=self.autopilot.home_is_item_0)
                self.fence = MissionClient(self.conn, **clients, mission_type=MISSION_TYPE_FENCE)
                self._request_streams()
                self.connections += 1
                self.log(f"connected to system {self.target_system} ({self.autopilot.name}) "
                         f"on {self.address}")
                return
        raise self._no_heartbeat(timeout)

    def _no_heartbeat(self, timeout: float) -> LinkLost:
        """Why no heartbeat arrived: silence, or signed traffic that failed our check."""
        signing = self.conn.mav.signing
        if self.signing_key is not None and signing.reject_count:
            bad, unsigned = signing.badsig_count, signing.reject_count - signing.badsig_count
            what = []
            if bad:
                what.append(f"{bad} signed packets whose signature does not match our key "
                            "(wrong signing key?)")
            if unsigned > 0:
                what.append(f"{unsigned} unsigned packets (the vehicle does not sign: is "
                            "signing set up on it?)")
            return SigningRejected(f"no heartbeat we could accept from {self.address} within "
                                   f"{timeout:g} s: signed traffic seen and rejected: "
                                   f"{'; '.join(what)}")
        return LinkLost(f"no heartbeat from an autopilot on {self.address} within {timeout:g} s")

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None
            self.mission = None
            self.fence = None

    def _is_autopilot(self, msg) -> bool:
        return (msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS
                and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID)

    def _request_streams(self) -> None:
        """Ask for telemetry at 4 Hz (ArduPilot streams only what a GCS asks for)."""
        self.conn.mav.request_data_stream_send(self.target_system, self.target_component,
                                               mavlink.MAV_DATA_STREAM_ALL, 4, 1)

    def _send_gcs_heartbeat(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.conn is not None and (force or now - self._last_gcs_heartbeat >= 1.0):
            self._last_gcs_heartbeat = now
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                         0, 0, mavlink.MAV_STATE_ACTIVE)

    def pump(self, duration: float) -> None:
        """Read and parse whatever arrives for `duration` seconds; keep our heartbeat going."""
        if self.conn is None:
            time.sleep(duration)
            return
        deadline = time.monotonic() + duration
        while (remaining := deadline - time.monotonic()) > 0:
            self._send_gcs_heartbeat()
            self.conn.recv_match(blocking=True, timeout=min(remaining, 0.5))

    def interrupt(self, reason: str | None) -> None:
        """Make the waits of a running sequence raise Interrupted(reason) (None: stop doing so).
        Safe to call from any thread."""
        self._interrupt = reason

    def _check_interrupt(self) -> None:
        if self._interrupt is not None:
            raise Interrupted(self._interrupt)

    def check_link(self) -> None:
        if not self.link_up:
            raise LinkLost(f"no heartbeat from the vehicle for {self.heartbeat_timeout:g} s")

    def _unsigned_hint(self) -> str:
        """A reason to add when the vehicle does not answer: it signs and we do not."""
        if self.conn is not None and self.signing_key is None and self.conn.mav.signing.sig_count:
            return ("; the vehicle signs its messages and ours go out unsigned (set the "
                    "signing key)")
        return ""

    # ---- telemetry ----
    def _on_message(self, conn, msg) -> None:
        """pymavlink hook: every parsed message passes here, whoever is reading."""
        self._send_gcs_heartbeat()
        if msg.get_srcSystem() != self.target_system and self.target_system:
            return
        t, kind = self.telemetry, msg.get_type()
        if self.target_system and msg.get_srcComponent() == self.target_component:
            t.last_heard = time.monotonic()
            if kind in _TIMED_MESSAGES:
                self._note_boot_time(msg.time_boot_ms)
        if kind == "HEARTBEAT" and self._is_autopilot(msg):
            t.last_heard = t.heartbeat_at = time.monotonic()
            t.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            t.mode = self.autopilot.mode_name(msg.custom_mode)
            self._note_mode(t.mode)
        elif kind == "GLOBAL_POSITION_INT":
            t.lat, t.lon = msg.lat / 1e7, msg.lon / 1e7
            t.alt_amsl, t.alt_rel = msg.alt / 1e3, msg.relative_alt / 1e3
            t.heading = None if msg.hdg == 65535 else msg.hdg / 100
        elif kind == "GPS_RAW_INT":
            t.fix_type = msg.fix_type
            t.eph = None if msg.eph == 65535 else msg.eph / 100
            t.epv = None if msg.epv == 65535 else msg.epv / 100
            # MAVLink 2 extensions: 0 means "not reported"
            t.alt_ellipsoid = getattr(msg, "alt_ellipsoid", 0) / 1e3 or None
            t.h_acc = getattr(msg, "h_acc", 0) / 1e3 or None
            t.v_acc = getattr(msg, "v_acc", 0) / 1e3 or None
        elif kind == "EXTENDED_SYS_STATE":
            t.landed_state = msg.landed_state
        elif kind == "SYS_STATUS":
            t.battery_remaining = None if msg.battery_remaining < 0 else msg.battery_remaining
        elif kind == "HOME_POSITION":
            t.home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1e3)
        elif kind == "STATUSTEXT":
            t.statustext.append(msg.text)
            self.log(f"vehicle: {msg.text}")
        elif kind == "MISSION_CURRENT":
            went_back = t.mission_current is not None and msg.seq < t.mission_current
            t.mission_current = msg.seq
            if self._progress_last_seq is not None and t.mode == self.autopilot.mission:
                self._mark_reached(msg.seq - 1)  # the current item is k: all before k are done
                self._track_lap(msg.seq, jumped=went_back)
        elif kind == "MISSION_ITEM_REACHED" and self._progress_last_seq is not None:
            self._mark_reached(msg.seq)
            if self._loop is not None and msg.seq == self._loop.end:
                self._close_lap()

    def _note_boot_time(self, boot_ms: int) -> None:
        """A vehicle clock that goes back is a vehicle that restarted."""
        last = self.telemetry.boot_ms
        self.telemetry.boot_ms = boot_ms
        if last is not None and boot_ms + BOOT_TIME_SLACK_MS < last:
            self._rebooted(f"its boot clock went back from {last / 1000:.1f} s to "
                           f"{boot_ms / 1000:.1f} s")

    def _note_mode(self, mode: str) -> None:
        """A disarmed vehicle back in its boot mode after a heartbeat had shown the mode we set
        has restarted (the boot clock usually says so first; this catches a clock we have not
        seen yet). Heartbeats sent before the change took effect prove nothing."""
        expected = self._expected_mode
        if expected is None:
            return
        if mode == expected:
            self._expected_mode_seen = True
        elif self._expected_mode_seen and mode in BOOT_MODES and not self.telemetry.armed:
            self._rebooted(f"its mode reset to {mode} (was {expected})")

    def _rebooted(self, why: str) -> None:
        self.reboots += 1
        self.reboot_reason = f"the vehicle restarted: {why}"
        self._expected_mode = None
        # Its position from before the restart is stale: a restarted ArduCopter refuses GUIDED
        # until its new fix, so the sequence's start over waits for the next position report.
        self.telemetry.lat = self.telemetry.lon = None
        self.log(self.reboot_reason)

    def _mark_reached(self, seq: int) -> None:
        """Record items up to `seq` as reached, in order (MISSION_ITEM_REACHED can be lost)."""
        reached = self.telemetry.reached
        first = reached[-1] + 1 if reached else self._first_flown_seq
        reached.extend(range(first, min(seq, self._progress_last_seq) + 1))

    def _track_lap(self, seq: int, jumped: bool) -> None:
        """A looping mission's lap is open while the vehicle flies to the lap's items after its
        first; going back (the DO_JUMP) closes an open lap whose closing arrival was lost."""
        loop = self._loop
        if loop is None:
            return
        if jumped:
            self._close_lap()
        if loop.first < seq <= loop.end:
            self._lap_open = True

    def _close_lap(self) -> None:
        if self._lap_open:
            self._lap_open = False
            self.telemetry.laps_done += 1

    def track_progress(self, mission: Mission | None) -> None:
        """Start (or stop, with None) recording reached items and laps for this mission."""
        self.telemetry.reached = []
        self.telemetry.laps_done = 0
        self._progress_last_seq = mission.last_seq if mission else None
        self._loop = mission.loop if mission else None
        self._lap_open = False
        self._first_flown_seq = mission.first_flown_seq if mission else 1
        self._disarmed_at = None
        self._reboots_at_start = self.reboots

    def mission_done(self, mission: Mission) -> bool:
        """True once every item is reached (or the last waypoint is and the vehicle is back on
        the ground); False while it flies. MissionStopped if it disarmed before that (or
        VehicleRebooted if it restarted)."""
        if self.reboots != self._reboots_at_start:
            raise VehicleRebooted(f"{self.reboot_reason}; the mission was lost at item "
                                  f"{self.telemetry.mission_current}")
        reached = self.telemetry.reached
        if reached and reached[-1] >= mission.last_seq:
            return True
        if self.telemetry.armed:
            self._disarmed_at = None
            return False
        if reached and reached[-1] >= mission.last_seq - 1:
            self._mark_reached(mission.last_seq)  # landed after the last waypoint: LAND/RTL done
            return True
        # Disarmed early, or the last MISSION_ITEM_REACHED / MISSION_CURRENT was lost: listen
        # for one heartbeat timeout (they are streamed) before calling the mission stopped.
        self._disarmed_at = self._disarmed_at or time.monotonic()
        if time.monotonic() - self._disarmed_at < self.heartbeat_timeout:
            return False
        raise MissionStopped(f"vehicle disarmed at item {self.telemetry.mission_current} "
                             f"before the mission finished{self._reason()}")

    # ---- commands ----
    def command(self, command: int, *params: float, timeout: float | None = None,
                confirm: Callable[[float], bool] | None = None) -> int:
        """COMMAND_LONG, resent (confirmation counting up) after the link's round-trip timeout
        until answered or the budget of `sends()` x `timeout` has passed; returns the
        MAV_RESULT. IN_PROGRESS acks extend the wait. `confirm(sent_at)` says whether the
        command's effect is already visible in telemetry (the mode or arming in a heartbeat that
        came after `sent_at`): on a lossy link that counts as ACCEPTED when the ack is lost.
        Raises LinkLost when nothing answers."""
        p = list(params) + [0.0] * (7 - len(params))
        timeout = timeout or self.command_timeout
        first_sent = time.monotonic()
        budget_end = first_sent + self.sends() * timeout
        confirmation = 0
        while True:
            self._check_interrupt()
            self.conn.mav.command_long_send(self.target_system, self.target_component, command,
                                            confirmation, *p)
            sent_at = time.monotonic()
            wait_end = min(budget_end, sent_at + self.rtt.timeout(
                COMMAND_MIN_RETRANSMIT, timeout, timeout))
            while (remaining := wait_end - time.monotonic()) > 0:
                ack = self.conn.recv_match(type="COMMAND_ACK", blocking=True,
                                           timeout=min(remaining, 0.1) if confirm else remaining)
                if confirm is not None and confirm(first_sent):
                    return mavlink.MAV_RESULT_ACCEPTED
                if ack is None or ack.command != command:
                    continue
                if ack.get_srcSystem() != self.target_system:
                    continue
                if confirmation == 0:  # Karn: only a first attempt times the link
                    self.rtt.sample(time.monotonic() - sent_at)
                if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                    budget_end = wait_end = time.monotonic() + timeout
                    continue
                return ack.result
            if time.monotonic() >= budget_end:
                raise LinkLost(f"{command_name(command)}: no COMMAND_ACK after "
                               f"{confirmation} resends{self._unsigned_hint()}")
            confirmation = min(confirmation + 1, 255)

    def sends(self) -> int:
        """How often a command or parameter request may be sent before the link counts as
        lost: `command_retries` + 1 on a clean link, more on a lossy one (`sends_needed`, from
        the packet loss pymavlink counts in the vehicle's sequence numbers; the uplink is
        assumed to lose what the downlink does, as a radio link does)."""
        return sends_needed(self.conn.packet_loss() / 100.0, self.command_retries + 1)

    def command_ok(self, command: int, *params: float,
                   confirm: Callable[[float], bool] | None = None) -> None:
        """A command that must be ACCEPTED; CommandRefused says the vehicle's reason."""
        result = self.command(command, *params, confirm=confirm)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise CommandRefused(f"{command_name(command)} refused: {result_name(result)}"
                                 f"{self._reason()}")

    def _reason(self) -> str:
        return f" ({self.telemetry.statustext[-1]})" if self.telemetry.statustext else ""

    def _heartbeat_shows(self, check: Callable[[Telemetry], bool]) -> Callable[[float], bool]:
        """A confirm() for command(): a heartbeat newer than the first send shows `check`."""
        return lambda sent_at: self.telemetry.heartbeat_at > sent_at and check(self.telemetry)

    def wait_for(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        """Pump messages until condition() holds; FlightTimeout or LinkLost otherwise."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise FlightTimeout(f"timed out after {timeout:g} s waiting for {what}")
            self._check_interrupt()
            self.check_link()
            self.pump(0.05)

    def set_mode(self, mode: str) -> None:
        """MAV_CMD_DO_SET_MODE with the autopilot's custom mode. ArduPilot acks ACCEPTED only
        once the mode has changed, so the ack confirms it (no wait for the 1 Hz heartbeat); a
        heartbeat showing the mode confirms it as well, when the ack is lost."""
        try:
            params = self.autopilot.mode_params(mode)
        except KeyError as exc:
            raise CommandRefused(exc.args[0]) from None
        if self._expected_mode != mode:
            self._expected_mode, self._expected_mode_seen = mode, False
        if self.telemetry.mode == mode:  # a heartbeat (or an earlier ack) showed it
            self._expected_mode_seen = True
            return
        self.command_ok(mavlink.MAV_CMD_DO_SET_MODE, *params,
                        confirm=self._heartbeat_shows(lambda t: t.mode == mode))
        # Confirmed (heartbeats sent before the change arrive before its ack): a later boot
        # mode in a heartbeat means a restart, even if none showed this mode yet.
        self.telemetry.mode, self._expected_mode_seen = mode, True

    def read_param(self, name: str, timeout: float | None = None) -> float:
        """A parameter's value (PARAM_REQUEST_READ, resent on silence like a command);
        LinkLost when no PARAM_VALUE answers (no such parameter, or no parameter protocol)."""
        timeout = timeout or self.command_timeout
        sends = self.sends()
        budget_end = time.monotonic() + sends * timeout
        while time.monotonic() < budget_end:
            self._check_interrupt()
            self.conn.mav.param_request_read_send(self.target_system, self.target_component,
                                                  name.encode(), -1)
            wait_end = min(budget_end, time.monotonic() + self.rtt.timeout(
                COMMAND_MIN_RETRANSMIT, timeout, timeout))
            while (remaining := wait_end - time.monotonic()) > 0:
                msg = self.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=remaining)
                if (msg is not None and msg.get_srcSystem() == self.target_system
                        and msg.param_id == name):
                    return msg.param_value
        raise LinkLost(f"parameter {name}: no PARAM_VALUE after {sends - 1} "
                       f"resends (not a parameter of this vehicle?){self._unsigned_hint()}")

    def set_speed(self, speed: float) -> None:
        """Cruise (ground) speed for the mission, MAV_CMD_DO_CHANGE_SPEED."""
        self.command_ok(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, speed, -1)

    def wait_position(self, timeout: float) -> None:
        self.wait_for(lambda: self.telemetry.has_position, timeout, "a position (GPS fix)")

    def arm(self, timeout: float) -> None:
        """Arm, retrying while the vehicle says it is not ready yet (pre-arm checks).

        The command is always sent, never skipped on the strength of the telemetry: a vehicle
        that has just landed and disarmed can still read armed until its next heartbeat. The
        ACCEPTED ack confirms the arming (arming an armed vehicle is accepted too), as does a
        heartbeat sent after it that reads armed."""
        deadline = time.monotonic() + timeout
        while True:
            result = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1,
                                  confirm=self._heartbeat_shows(lambda t: t.armed))
            if result == mavlink.MAV_RESULT_ACCEPTED:
                self.telemetry.armed = True
                return
            if result not in _NOT_READY or time.monotonic() > deadline:
                raise CommandRefused(f"arming refused: {result_name(result)}{self._reason()}")
            self.pump(1.0)

    def disarm(self) -> None:
        """Disarm (on the ground: ArduPilot and PX4 refuse it in flight without force)."""
        self.command_ok(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                        confirm=self._heartbeat_shows(lambda t: not t.armed))
        self.telemetry.armed = False

    def takeoff(self, altitude: float, timeout: float) -> None:
        """MAV_CMD_NAV_TAKEOFF (ArduPilot, GUIDED), then wait until 90% of the altitude. A
        climb seen in telemetry confirms the command when its ack is lost."""
        climbing = lambda sent_at: (self.telemetry.alt_rel or 0.0) > 0.3  # noqa: E731
        result = self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, altitude,
                              confirm=climbing)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            # After a lost ack we resend, and the vehicle refuses the copy ("already flying")
            # because the first one has it climbing: look before calling it a refusal.
            self.pump(0.5)
            if self.telemetry.on_ground and (self.telemetry.alt_rel or 0.0) < 0.2:
                raise CommandRefused(f"{command_name(mavlink.MAV_CMD_NAV_TAKEOFF)} refused: "
                                     f"{result_name(result)}{self._reason()}")
        self.wait_for(lambda: (self.telemetry.alt_rel or 0.0) >= 0.9 * altitude, timeout,
                      f"take-off to {altitude:g} m")

    # ---- the flight sequence ----
    def fly(self, mission: Mission, *, speed: float | None = None,
            attempts: int = 3, arm_timeout: float = 30.0, takeoff_timeout: float = 60.0,
            on_stage: Callable[[str], None] = lambda stage: None,
            before_start: Callable[[], None] = lambda: None, restarts: int = 2) -> list:
        """Upload and verify `mission`, then start it the way the autopilot wants it.

        A vehicle that restarts during the sequence (VehicleRebooted) has lost its mode and
        perhaps its mission: the sequence starts over, up to `restarts` times. Whatever fails
        while the vehicle is armed on the ground, it is disarmed and the error says so: a
        vehicle is never left armed on the ground. `before_start()` runs once the mission is
        on the vehicle (the bridge uploads the fence there). Returns the transfer reports."""
        for attempt in range(restarts + 1):
            try:
                return self._fly_once(mission, speed, attempts, arm_timeout, takeoff_timeout,
                                      on_stage, before_start)
            except VehicleRebooted as exc:
                if attempt == restarts:
                    raise self._disarmed_on_ground(exc)
                self.log(f"{exc}; starting the mission over")
            except (VehicleError, MissionError) as exc:
                raise self._disarmed_on_ground(exc)
        raise AssertionError("unreachable")

    def _fly_once(self, mission: Mission, speed: float | None, attempts: int,
                  arm_timeout: float, takeoff_timeout: float,
                  on_stage: Callable[[str], None], before_start: Callable[[], None]) -> list:
        """On the ground: wait for a position, hold mode, upload, then the autopilot's take-off
        (ArduPilot: arm, take off in GUIDED, AUTO; PX4: arm, AUTO.MISSION). Already flying (a
        plan replacing the running one): hold first so the vehicle stays put while the mission
        changes, upload, set current to the first item after the take-off, mission mode. The
        hold mode before the upload also times the link, so the upload retransmits early from
        its first message."""
        self.check_link()
        self.track_progress(None)
        reboots = self.reboots
        ap = self.autopilot
        mission = mission.for_autopilot(ap.home_is_item_0)
        flying = self.telemetry.armed and not self.telemetry.on_ground
        if not flying:
            self.wait_position(arm_timeout)  # ArduCopter enters GUIDED only with a position
        self.set_mode(ap.hold)
        reports = self.mission.upload_verified(mission.items, attempts=attempts)
        before_start()
        self._check_no_reboot(reboots, "the upload")
        # In the air there is nothing to take off to: start at the first item after it.
        self.mission.set_current(mission.first_seq_after_takeoff if flying
                                 else mission.first_flown_seq)
        on_stage("starting")
        if not flying:
            self.set_mode(ap.hold)  # confirmed again right before arming
            self._check_no_reboot(reboots, "the start")
            self.arm(arm_timeout)
            if ap.takeoff_in_hold:
                self.takeoff(mission.takeoff_altitude, takeoff_timeout)
        if speed:
            try:
                self.set_speed(speed)
            except CommandRefused as exc:  # the vehicle flies at its own default speed
                self.log(f"speed {speed:g} m/s not set: {exc}")
        self._check_no_reboot(reboots, "the take-off")
        self.track_progress(mission)
        self.set_mode(ap.mission)
        return reports

    def _check_no_reboot(self, since: int, during: str) -> None:
        if self.reboots != since:
            raise VehicleRebooted(f"{self.reboot_reason} during {during}")

    def _disarmed_on_ground(self, exc: Exception) -> Exception:
        """Disarm a vehicle a failed sequence left armed on the ground; the error says what
        was done (or why it could not be)."""
        t = self.telemetry
        if not (t.armed and t.on_ground):
            return exc
        try:
            self.disarm()
            note = "the vehicle was armed on the ground and has been disarmed"
        except VehicleError as failed:
            note = f"the vehicle is armed on the ground and could not be disarmed: {failed}"
        self.log(note)
        exc.args = (f"{exc}; {note}",)
        return exc

    # ---- commands a ground station gives in flight ----
    def hold(self) -> None:
        """Stop and hover where it is (ArduPilot GUIDED, PX4 AUTO.LOITER)."""
        self.track_progress(None)
        self.set_mode(self.autopilot.hold)

    def land(self) -> None:
        self.track_progress(None)
        self.set_mode(self.autopilot.land)

    def return_home(self) -> None:
        self.track_progress(None)
        self.set_mode(self.autopilot.rtl)
