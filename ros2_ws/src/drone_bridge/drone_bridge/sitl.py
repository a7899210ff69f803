"""`drone-sitl`: a simulated quadrotor speaking MAVLink 2 like ArduCopter's SITL, in its own
process: heartbeat and telemetry, the mission protocol (both request styles; flight plan and
geofence), commands with COMMAND_ACK, the parameter protocol with ArduCopter's names, fences
enforced per FENCE_ACTION, kinematic flight with a speedup factor, fault injection and message
signing (timestamps persisted across restarts). Every message type it does not handle is logged
once.

    drone-sitl --address udpin:127.0.0.1:14550 --home -35.3632,149.1652,584 --speedup 20
    drone-sitl --address udpout:127.0.0.1:14550     # to a GCS that listens (QGC, MAVProxy)

The flight model lives in sitl_vehicle, the mission protocol in sitl_mission, the parameters in
sitl_params, streamed messages in sitl_telemetry, the radio (faults, signing) in sitl_link; this
module wires them to a socket and runs the loop.
"""
from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported anywhere in this process

import argparse  # noqa: E402
import ipaddress  # noqa: E402
import logging  # noqa: E402
import math  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from drone_bridge.sitl_link import Faults, FaultyLink  # noqa: E402
from drone_bridge.sitl_mission import REQUEST_STYLES, MissionServer  # noqa: E402
from drone_bridge.sitl_params import BY_NAME as PARAM_NAMES  # noqa: E402
from drone_bridge.sitl_personality import ARDUCOPTER, PERSONALITIES, Personality  # noqa: E402
from drone_bridge.sitl_params import ParamStore, parse_assignment  # noqa: E402
from drone_bridge.sitl_telemetry import Telemetry  # noqa: E402
from drone_bridge.sitl_vehicle import (  # noqa: E402
    ABSOLUTE_FRAMES, FORCE_DISARM_MAGIC, FlightParams, Mode, Refused, Vehicle)

log = logging.getLogger("drone-sitl")

DEFAULT_ADDRESS = "udpin:127.0.0.1:14550"
DEFAULT_HOME = (-35.363262, 149.165237, 584.0)  # ArduPilot SITL's default location (CMAC)
ADDRESS_KINDS = ("udpin", "udpout", "udp", "tcpin", "tcp")
COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1
LOOP_PERIOD = 0.02  # wall seconds between simulation steps when nothing arrives
UDP_PEER_TIMEOUT = 10  # a listening UDP link sends to every peer heard from within this (s)
# Messages a ground station sends that need no answer from this vehicle (not logged).
QUIETLY_IGNORED = {"HEARTBEAT", "BAD_DATA"}


@dataclass(frozen=True)
class SitlConfig:
    address: str = DEFAULT_ADDRESS
    home: tuple[float, float, float] = DEFAULT_HOME
    speedup: float = 1.0
    request_style: str = "ardupilot"
    sysid: int = 1
    signing_key: bytes | None = None
    faults: Faults = field(default_factory=Faults)
    flight: FlightParams = field(default_factory=FlightParams)
    max_items: int = 700
    item_timeout: float = 0.25
    upload_timeout: float = 8.0
    reboot_after_items: int = 0
    reboot_at: float = 0.0
    params: tuple[tuple[str, float], ...] = ()  # NAME=VALUE given on the command line
    personality: Personality = ARDUCOPTER
    signing_store: str | None = None  # where signing timestamps persist across restarts


class SitlEndpoint:
    """One simulated vehicle on one MAVLink connection."""

    def __init__(self, config: SitlConfig):
        self.config = config
        conn = mavutil.mavlink_connection(config.address, source_system=config.sysid,
                                          source_component=COMPONENT_ID, dialect="ardupilotmega",
                                          udp_timeout=UDP_PEER_TIMEOUT)
        self.link = FaultyLink(conn, config.faults)
        if config.signing_key is not None:
            self.link.setup_signing(config.signing_key, config.signing_store)
        self.mav = self.link.mav
        self.params = ParamStore(config.flight, config.sysid)
        for name, value in config.params:
            problem = self.params.set(name, value)
            if problem:
                raise ValueError(problem)
        self.personality = config.personality
        self.vehicle = self._new_vehicle()
        self.telemetry = Telemetry(self.mav, lambda: self.vehicle, config.speedup,
                                   self.personality)
        self.mission = MissionServer(self.mav, self.vehicle, request_style=config.request_style,
                                     max_items=config.max_items, item_timeout=config.item_timeout,
                                     upload_timeout=config.upload_timeout,
                                     on_item=self._on_item_received,
                                     seq_offset=self.personality.seq_offset)
        self.stopping = False
        self.reboot_requested = False
        self._items_received = 0
        self._reboots_done = 0
        self._peers: set[tuple[int, int]] = set()
        self._rejections_reported: dict[str, float] = {}
        self._ignored: set[str] = set()  # message types logged once as not handled
        self._commands = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            mavlink.MAV_CMD_NAV_LAND: lambda p, m: self.vehicle.set_mode(Mode.LAND),
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda p, m: self.vehicle.set_mode(Mode.RTL),
            mavlink.MAV_CMD_MISSION_START: lambda p, m: self.vehicle.start_mission(
                int(p[0]) + self.personality.seq_offset if p[0] else 0),
            mavlink.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: lambda p, m: self.vehicle.set_current(
                int(p[0]) + self.personality.seq_offset),
            mavlink.MAV_CMD_DO_CHANGE_SPEED: lambda p, m: self.vehicle.set_speed(p[1]),
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            mavlink.MAV_CMD_GET_HOME_POSITION: lambda p, m: self._send_message(
                mavlink.MAVLINK_MSG_ID_HOME_POSITION),
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: lambda p, m: self._send_message(
                mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
            mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._cmd_reboot,
            mavlink.MAV_CMD_DO_FENCE_ENABLE: lambda p, m: self.vehicle.enable_fence(round(p[0])),
        }
        self._param_handlers = {"PARAM_REQUEST_LIST": self._on_param_request_list,
                                "PARAM_REQUEST_READ": self._on_param_request_read,
                                "PARAM_SET": self._on_param_set}

    # ----- the loop -----
    def run(self) -> None:
        log.info("listening on %s as system %d (speedup %g, %s requests%s)", self.config.address,
                 self.config.sysid, self.config.speedup, self.config.request_style,
                 ", signed" if self.config.signing_key else "")
        self._boot()
        last = time.monotonic()
        while not self.stopping:
            now = time.monotonic()
            self.vehicle.step((now - last) * self.config.speedup)
            last = now
            for msg in self.link.poll():
                try:
                    self._dispatch(msg, now)
                except Exception:  # a malformed message must never take the vehicle down
                    log.exception("error handling %s", msg)
            self._report_rejections(now)
            self.mission.update(now)
            self._publish_events()
            self.telemetry.send_due(now)
            self.link.flush()
            self.link.save_signing_state_due()
            if self.reboot_requested or self._reboot_time_reached():
                self.reboot()
            self.link.wait(max(0.0, min(LOOP_PERIOD, self.telemetry.next_wakeup() - now)))
        log.info("shutting down; link: %s", self.link.stats)
        self.link.save_signing_state()
        self.link.conn.close()

    def _boot(self) -> None:
        self.telemetry.restart()
        self.vehicle.say(mavlink.MAV_SEVERITY_INFO, self.personality.banner)
        self._publish_events()

    def reboot(self) -> None:
        """Forget the mission and all state and start again, as a power cycle would."""
        log.warning("rebooting (mission and state are lost)")
        self.reboot_requested = False
        self._reboots_done += 1
        self.link.save_signing_state()
        self.vehicle = self._new_vehicle()
        self.mission.vehicle = self.vehicle
        self.mission.reset()
        self.mav.seq = 0
        self._boot()

    def _new_vehicle(self) -> Vehicle:
        """A vehicle as it boots: the stored parameters, the personality's behaviour."""
        vehicle = Vehicle(self.config.home, self.params.flight(self.config.flight))
        vehicle.starts_mission_on_ground = self.personality.starts_mission_on_ground
        vehicle.fence_on_upload = self.personality.fence_on_upload
        return vehicle

    def _reboot_time_reached(self) -> bool:
        at = self.config.reboot_at
        return at > 0 and self._reboots_done == 0 and self.vehicle.time >= at

    def _on_item_received(self, seq: int) -> None:
        self._items_received += 1
        n = self.config.reboot_after_items
        if n > 0 and self._reboots_done == 0 and self._items_received >= n:
            self.reboot()

    # ----- incoming -----
    def _dispatch(self, msg: mavlink.MAVLink_message, now: float) -> None:
        kind = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if peer not in self._peers and peer[0] != self.config.sysid:
            self._peers.add(peer)
            log.info("GCS %d/%d connected", *peer)
        if not self._addressed_to_us(msg):
            return
        if self.mission.handles(kind):
            self.mission.handle(msg, now)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._on_command(msg)
        elif kind == "SET_MODE":
            self._on_set_mode_message(msg)
        elif kind in self._param_handlers:
            self._param_handlers[kind](msg)
        elif kind not in QUIETLY_IGNORED and kind not in self._ignored:
            self._ignored.add(kind)
            log.info("ignoring %s messages (not simulated; logged once)", kind)

    def _addressed_to_us(self, msg: mavlink.MAVLink_message) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.config.sysid) and component in (0, COMPONENT_ID)

    def _on_command(self, msg: mavlink.MAVLink_message) -> None:
        if msg.get_type() == "COMMAND_LONG":
            params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                      msg.param7]
        else:
            params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z]
        handler = self._commands.get(msg.command)
        if handler is None:
            log.info("unsupported command %d", msg.command)
            result = mavlink.MAV_RESULT_UNSUPPORTED
        else:
            result = self._carry_out(lambda: handler(params, msg), f"command {msg.command}")
        self.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(),
                                  msg.get_srcComponent())

    def _on_set_mode_message(self, msg: mavlink.MAVLink_message) -> None:
        result = self._carry_out(lambda: self._set_mode(msg.base_mode, msg.custom_mode),
                                 "SET_MODE")
        self.mav.command_ack_send(mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0,
                                  msg.get_srcSystem(), msg.get_srcComponent())

    def _carry_out(self, action, what: str) -> int:
        """Run a command; a refusal becomes its MAV_RESULT and a STATUSTEXT with the reason."""
        try:
            action()
        except Refused as refused:
            log.info("%s refused: %s", what, refused.reason)
            self.vehicle.say(mavlink.MAV_SEVERITY_WARNING, refused.reason)
            return refused.result
        except (ValueError, OverflowError) as error:  # NaN or out-of-range parameters
            log.info("%s refused: bad parameter (%s)", what, error)
            self.vehicle.say(mavlink.MAV_SEVERITY_WARNING, f"{what}: bad parameter")
            return mavlink.MAV_RESULT_DENIED
        return mavlink.MAV_RESULT_ACCEPTED

    def _cmd_arm_disarm(self, params: list[float], msg) -> None:
        if params[0] >= 0.5:
            self.vehicle.arm()
        else:
            self.vehicle.disarm(force=round(params[1]) == FORCE_DISARM_MAGIC)

    def _cmd_takeoff(self, params: list[float], msg) -> None:
        altitude = params[6]
        if msg.get_type() == "COMMAND_INT" and msg.frame in ABSOLUTE_FRAMES:
            altitude -= self.config.home[2]
        self.vehicle.takeoff(altitude)

    def _cmd_set_mode(self, params: list[float], msg) -> None:
        self._check_custom(int(params[0]))
        self._enter(self.personality.mode_from_command(params))

    def _set_mode(self, base_mode: int, custom_mode: int) -> None:
        self._check_custom(base_mode)
        self._enter(self.personality.mode_from_custom(custom_mode))

    def _check_custom(self, base_mode: int) -> None:
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            raise Refused("Mode change: only custom modes are supported")

    def _enter(self, mode: Mode) -> None:
        self.vehicle.set_mode(mode)
        log.info("mode %s", mode.name)

    # ----- parameters -----
    def _send_param(self, name: str) -> None:
        self.mav.param_value_send(name.encode(), self.params.values[name],
                                  self.params.mav_type(name), len(self.params.values),
                                  self.params.names.index(name))

    def _on_param_request_list(self, msg) -> None:
        for name in self.params.names:
            self._send_param(name)

    def _on_param_request_read(self, msg) -> None:
        names = self.params.names
        if 0 <= msg.param_index < len(names):
            self._send_param(names[msg.param_index])
        elif msg.param_id in self.params.values:
            self._send_param(msg.param_id)
        else:
            log.info("PARAM_REQUEST_READ of unknown parameter %r (index %d)", msg.param_id,
                     msg.param_index)

    def _on_param_set(self, msg) -> None:
        problem = self.params.set(msg.param_id, msg.param_value)
        if problem:
            log.info("PARAM_SET refused: %s", problem)
            if msg.param_id in self.params.values:  # answer with the value it keeps
                self._send_param(msg.param_id)
            return
        log.info("parameter %s = %g", msg.param_id, self.params.values[msg.param_id])
        self.vehicle.set_params(self.params.flight(self.vehicle.params))
        self._send_param(msg.param_id)

    def _cmd_request_message(self, params: list[float], msg) -> None:
        self._send_message(int(params[0]))

    def _send_message(self, msg_id: int) -> None:
        if not self.telemetry.knows(msg_id):
            raise Refused(f"Message {msg_id} is not available", mavlink.MAV_RESULT_UNSUPPORTED)
        self.telemetry.send(msg_id)

    def _cmd_set_message_interval(self, params: list[float], msg) -> None:
        msg_id = int(params[0])
        if not self.telemetry.knows(msg_id):
            raise Refused(f"Message {msg_id} is not available", mavlink.MAV_RESULT_UNSUPPORTED)
        self.telemetry.set_interval(msg_id, params[1])

    def _cmd_reboot(self, params: list[float], msg) -> None:
        if round(params[0]) != 1:
            raise Refused("Only autopilot reboot (param1=1) is simulated",
                          mavlink.MAV_RESULT_UNSUPPORTED)
        if self.vehicle.armed:
            raise Refused("Reboot: disarm first")
        self.reboot_requested = True  # after the ack has gone out

    # ----- outgoing events -----
    def _publish_events(self) -> None:
        for event in self.vehicle.drain_events():
            if event.kind == "text":
                severity, text = event.value
                log.info("STATUSTEXT %s", text)
                self.mav.statustext_send(severity, text.encode()[:50])
            elif event.kind == "reached":
                seq = event.value - self.personality.seq_offset
                log.info("reached item %d", seq)
                self.mav.mission_item_reached_send(seq)
            elif event.kind == "current":
                self.telemetry.send(mavlink.MAVLINK_MSG_ID_MISSION_CURRENT)
            elif event.kind == "home":
                self.telemetry.send(mavlink.MAVLINK_MSG_ID_HOME_POSITION)

    def _report_rejections(self, now: float) -> None:
        """Log and announce signature rejections, each kind at most once a second."""
        for text in sorted(set(self.link.take_rejections())):
            if now - self._rejections_reported.get(text, -math.inf) >= 1.0:
                self._rejections_reported[text] = now
                log.warning("signing: rejected %s", text)
                self.vehicle.say(mavlink.MAV_SEVERITY_WARNING, f"Rejected {text}"[:50])


# ----- command line -----
def parse_address(text: str, allow_remote: bool) -> str:
    """Check a pymavlink address (KIND:HOST:PORT); loopback only unless allowed."""
    kind, _, rest = text.partition(":")
    host, _, port = rest.rpartition(":")
    if kind not in ADDRESS_KINDS or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(
            f"bad address {text!r}: expected KIND:HOST:PORT with KIND one of "
            f"{', '.join(ADDRESS_KINDS)} (e.g. {DEFAULT_ADDRESS})")
    if not allow_remote:
        try:
            loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
        except ValueError:
            loopback = False
        if not loopback:
            raise argparse.ArgumentTypeError(
                f"address {text!r} is not on the loopback interface (use --allow-remote)")
    return text


def parse_home(text: str) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad home {text!r}: expected LAT,LON,ALT") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"home {text!r} is not a valid latitude/longitude")
    return lat, lon, alt


def parse_key(text: str) -> bytes:
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise argparse.ArgumentTypeError("the signing key must be 32 bytes as 64 hex digits")
    return key


def _bounded(kind, low: float, high: float | None = None, what: str = "value"):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be a number, not {text!r}") from None
        if value < low or (high is not None and value > high):
            span = f"between {low} and {high}" if high is not None else f"at least {low}"
            raise argparse.ArgumentTypeError(f"{what} must be {span}, not {text!r}")
        return value
    return parse


def _assignment(text: str) -> tuple[str, float]:
    try:
        return parse_assignment(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def default_signing_store(sysid: int) -> str:
    state = os.environ.get("XDG_STATE_HOME") or os.path.expanduser("~/.local/state")
    return os.path.join(state, "drone-sitl", f"signing-{sysid}.json")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drone-sitl", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    probability = _bounded(float, 0.0, 1.0, "a probability")
    positive = _bounded(float, 1e-3, what="a positive number")
    non_negative = _bounded(float, 0.0, what="a non-negative number")
    p.add_argument("--address", default=DEFAULT_ADDRESS,
                   help="pymavlink address: udpin:HOST:PORT listens for a ground station that "
                        "sends first (pymavlink udpout:, the bridge's default) and answers every "
                        f"peer heard within {UDP_PEER_TIMEOUT} s; udpout:HOST:PORT (or udp:) "
                        "sends to a ground station that listens (pymavlink udpin: + "
                        "wait_heartbeat(), QGroundControl and MAVProxy on 14550, MAVSDK "
                        "udpin://0.0.0.0:14540); tcpin:HOST:PORT serves TCP clients one at a "
                        "time (like ArduCopter SITL's tcp:5760); tcp:HOST:PORT connects to a "
                        "TCP server")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow an address that is not on 127.0.0.0/8")
    p.add_argument("--home", type=parse_home, default=DEFAULT_HOME, help="LAT,LON,ALT (AMSL m)")
    p.add_argument("--speedup", type=_bounded(float, 0.1, 1000.0, "speedup"), default=1.0,
                   help="simulated seconds per wall-clock second")
    p.add_argument("--request-style", choices=REQUEST_STYLES, default="ardupilot",
                   help="request upload items with MISSION_REQUEST (ardupilot) or "
                        "MISSION_REQUEST_INT (px4)")
    p.add_argument("--autopilot", choices=sorted(PERSONALITIES), default="ardupilot",
                   help="the flight stack to play: ardupilot (ArduCopter modes, home as "
                        "mission item 0) or px4 (PX4 main/sub modes such as AUTO.MISSION, "
                        "missions from item 0, take-off by arming in AUTO.MISSION)")
    p.add_argument("--sysid", type=_bounded(int, 1, 255, "sysid"), default=1,
                   help="MAVLink system id of the vehicle (component id is 1, the autopilot)")
    p.add_argument("--signing-key", type=parse_key, default=None,
                   help="MAVLink 2 signing secret (64 hex digits): sign all sent messages and "
                        "reject unsigned ones")
    p.add_argument("--signing-store", default=None, metavar="FILE",
                   help="where the signing timestamps persist, so packets captured before a "
                        "restart are refused after it (the signing spec); default: "
                        "$XDG_STATE_HOME/drone-sitl/signing-SYSID.json")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   type=_assignment,
                   help="set an ArduCopter parameter at boot (repeatable): "
                        f"{', '.join(sorted(PARAM_NAMES))}")
    faults = p.add_argument_group("fault injection")
    faults.add_argument("--loss", type=probability, default=0.0,
                        help="drop this fraction of packets in each direction")
    faults.add_argument("--loss-in", type=probability, default=None,
                        help="fraction of received packets to drop (overrides --loss)")
    faults.add_argument("--loss-out", type=probability, default=None,
                        help="fraction of sent packets to drop (overrides --loss)")
    faults.add_argument("--delay", type=non_negative, default=0.0,
                        help="one-way latency added to every packet, milliseconds")
    faults.add_argument("--duplicate", type=probability, default=0.0,
                        help="fraction of packets delivered twice, each direction")
    faults.add_argument("--seed", type=int, default=None, help="random seed for the faults")
    faults.add_argument("--reboot-after-items", type=_bounded(int, 0, what="an item count"),
                        default=0, help="reboot once after receiving this many upload items "
                                        "(0: never); SIGUSR1 reboots at any time")
    faults.add_argument("--reboot-at-seconds", type=non_negative, default=0.0,
                        help="reboot once at this simulated time after start (0: never)")
    flight = p.add_argument_group("vehicle")
    d = FlightParams()
    flight.add_argument("--cruise-speed", type=positive, default=d.cruise_speed, help="m/s")
    flight.add_argument("--climb-rate", type=positive, default=d.climb_rate, help="m/s")
    flight.add_argument("--descent-rate", type=positive, default=d.descent_rate, help="m/s")
    flight.add_argument("--acceleration", type=positive, default=d.acceleration, help="m/s^2")
    flight.add_argument("--acceptance-radius", type=positive, default=d.acceptance_radius,
                        help="waypoint reached within this distance, m")
    flight.add_argument("--rtl-altitude", type=non_negative, default=d.rtl_altitude,
                        help="RTL climbs to at least this height above home, m")
    flight.add_argument("--battery-capacity", type=positive, default=d.battery_capacity,
                        help="mAh (about 14 A when flying: low battery RTL at 20%%)")
    flight.add_argument("--geofence-radius", type=non_negative, default=0.0,
                        help="enable the fences with this circle radius around home, m "
                             "(FENCE_ENABLE=1, FENCE_RADIUS; breach -> FENCE_ACTION, RTL by "
                             "default); 0: fences off (FENCE_ENABLE=0)")
    flight.add_argument("--geofence-altitude", type=positive, default=d.geofence_altitude,
                        help="FENCE_ALT_MAX, m above home")
    flight.add_argument("--gps-delay", type=non_negative, default=d.gps_delay,
                        help="simulated seconds from boot to the first 3D fix")
    flight.add_argument("--disarm-delay", type=non_negative, default=d.disarm_delay,
                        help="auto-disarm after this many simulated seconds landed and idle "
                             "(0: never)")
    proto = p.add_argument_group("mission protocol")
    proto.add_argument("--max-items", type=_bounded(int, 1, 65535, "max items"), default=700,
                       help="mission capacity including home (more: MAV_MISSION_NO_SPACE)")
    proto.add_argument("--item-timeout", type=positive, default=0.25,
                       help="re-request an upload item after this many wall seconds")
    proto.add_argument("--upload-timeout", type=positive, default=8.0,
                       help="cancel an upload silent this long, wall seconds")
    p.add_argument("--verbose", "-v", action="store_true", help="log protocol details")
    return p


def config_from_args(args: argparse.Namespace) -> SitlConfig:
    faults = Faults(loss_in=args.loss if args.loss_in is None else args.loss_in,
                    loss_out=args.loss if args.loss_out is None else args.loss_out,
                    duplicate=args.duplicate, delay=args.delay / 1000.0, seed=args.seed)
    flight = FlightParams(
        cruise_speed=args.cruise_speed, climb_rate=args.climb_rate,
        descent_rate=args.descent_rate, acceleration=args.acceleration,
        acceptance_radius=args.acceptance_radius, rtl_altitude=args.rtl_altitude,
        battery_capacity=args.battery_capacity,
        geofence_radius=args.geofence_radius or FlightParams.geofence_radius,
        fence_enabled=args.geofence_radius > 0, geofence_altitude=args.geofence_altitude,
        gps_delay=args.gps_delay, disarm_delay=args.disarm_delay)
    return SitlConfig(address=args.address, home=args.home, speedup=args.speedup,
                      request_style=args.request_style, sysid=args.sysid,
                      signing_key=args.signing_key, faults=faults, flight=flight,
                      max_items=args.max_items, item_timeout=args.item_timeout,
                      upload_timeout=args.upload_timeout,
                      reboot_after_items=args.reboot_after_items,
                      reboot_at=args.reboot_at_seconds, params=tuple(args.param),
                      personality=PERSONALITIES[args.autopilot],
                      signing_store=args.signing_store or default_signing_store(args.sysid))


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        parse_address(args.address, args.allow_remote)
    except argparse.ArgumentTypeError as error:
        parser.error(str(error))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, stream=sys.stderr,
                        format="drone-sitl: %(message)s")
    try:
        endpoint = SitlEndpoint(config_from_args(args))
    except ValueError as error:
        parser.error(str(error))
    except OSError as error:
        print(f"drone-sitl: cannot open {args.address}: {error}", file=sys.stderr)
        return 1

    def stop(signum, frame) -> None:
        endpoint.stopping = True

    def reboot(signum, frame) -> None:
        endpoint.reboot_requested = True

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGUSR1, reboot)
    endpoint.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
