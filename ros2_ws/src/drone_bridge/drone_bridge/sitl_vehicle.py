"""The simulated quadrotor behind `drone-sitl`: a kinematic flight model with ArduCopter's flight
modes, arming rules, failsafes and mission execution.

No MAVLink I/O happens here. Commands are method calls that either succeed or raise `Refused`
with the reason and the MAV_RESULT to answer with; what the vehicle has to say (status texts,
items reached, current item changes) is queued as `Event`s that the endpoint drains and turns
into messages. Positions are metres East-North-Up about home, converted to lat/lon only through
`osm_map_server.geodesy`.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import shapely

from osm_map_server.geodesy import LocalFrame
from pymavlink.dialects.v20 import ardupilotmega as mavlink

GRAVITY = 9.80665
PHYSICS_STEP = 0.05  # simulated seconds per integration step
LAND_SLOWDOWN_ALTITUDE = 10.0  # metres: below this LAND descends at land_speed (ArduCopter)
FORCE_DISARM_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that forces disarming in flight


class Mode(enum.IntEnum):
    """ArduCopter's custom_mode numbers for the modes this vehicle flies."""

    STABILIZE = 0
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9
    BRAKE = 17


NEEDS_POSITION = {Mode.AUTO, Mode.GUIDED, Mode.LOITER, Mode.RTL, Mode.BRAKE}
ARMABLE = {Mode.STABILIZE, Mode.GUIDED, Mode.LOITER}
USER_TAKEOFF = {Mode.GUIDED, Mode.LOITER}

NAV_COMMANDS = {
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_TAKEOFF,
}
SUPPORTED_COMMANDS = NAV_COMMANDS | {mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_DO_JUMP}
GLOBAL_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
}
ABSOLUTE_FRAMES = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
POSITIONLESS_COMMANDS = {mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_DO_CHANGE_SPEED,
                         mavlink.MAV_CMD_DO_JUMP}
JUMP_FOREVER = -1  # AP_MISSION_JUMP_REPEAT_FOREVER
MAX_JUMPS_PER_ADVANCE = 64  # AP_Mission::get_next_cmd's max_loops: a jump chain longer ends it


class Refused(Exception):
    """A command the vehicle will not carry out now; `result` is the MAV_RESULT to answer."""

    def __init__(self, reason: str, result: int = mavlink.MAV_RESULT_DENIED):
        super().__init__(reason)
        self.reason = reason
        self.result = result


@dataclass(frozen=True)
class Event:
    """Something the vehicle reports: kind is "text" (value: (severity, text)), "reached"
    (value: seq), "current" (value: seq) or "home" (value: None)."""

    kind: str
    value: object = None


@dataclass(frozen=True)
class MissionItem:
    """One stored mission item, in MISSION_ITEM_INT form (x, y = degE7 in global frames)."""

    command: int
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1

    @property
    def has_location(self) -> bool:
        return self.frame in GLOBAL_FRAMES and (self.x != 0 or self.y != 0)


# AP_Mission::sanity_check_params: which of param1-4 may be NaN, per command (any other NaN,
# and any infinity, is MAV_MISSION_INVALID_PARAMn); param 4 (yaw) may be NaN on these.
NAN_PARAMS_ALLOWED = {mavlink.MAV_CMD_NAV_WAYPOINT: {4}, mavlink.MAV_CMD_NAV_LAND: {4},
                      mavlink.MAV_CMD_NAV_TAKEOFF: {4}, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF: {4},
                      mavlink.MAV_CMD_NAV_VTOL_LAND: {3, 4}}
_INVALID_PARAM = {1: mavlink.MAV_MISSION_INVALID_PARAM1, 2: mavlink.MAV_MISSION_INVALID_PARAM2,
                  3: mavlink.MAV_MISSION_INVALID_PARAM3, 4: mavlink.MAV_MISSION_INVALID_PARAM4}
LOCATION_ALT_MAX_M = 83_000  # ArduPilot's Location altitude limit


def item_problem(item: MissionItem) -> int | None:
    """The MAV_MISSION_RESULT that rejects this item on upload, or None when it is acceptable:
    ArduPilot's checks in their order (AP_Mission::mavlink_int_to_mission_cmd): NaN and
    infinite params 1-4, the command, then for commands with a location its latitude,
    longitude and altitude (param 7 is not looked at otherwise, so DO_CHANGE_SPEED may carry
    NaN there, as MAVSDK sends it)."""
    nan_ok = NAN_PARAMS_ALLOWED.get(item.command, set())
    for n, value in enumerate((item.param1, item.param2, item.param3, item.param4), start=1):
        if math.isinf(value) or (math.isnan(value) and n not in nan_ok):
            return _INVALID_PARAM[n]
    if item.command not in SUPPORTED_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.frame not in GLOBAL_FRAMES and not (
            item.frame == mavlink.MAV_FRAME_MISSION and item.command in POSITIONLESS_COMMANDS):
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if item.command in POSITIONLESS_COMMANDS:
        return None
    if abs(item.x) > 90 * 10**7:
        return mavlink.MAV_MISSION_INVALID_PARAM5_X
    if abs(item.y) > 180 * 10**7:
        return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    if not math.isfinite(item.z) or abs(item.z) >= LOCATION_ALT_MAX_M:
        return mavlink.MAV_MISSION_INVALID_PARAM7
    return None


FENCE_ALT_MAX, FENCE_CIRCLE, FENCE_POLYGON = 1, 2, 4  # FENCE_TYPE bits
FENCE_ACTIONS = {1: Mode.RTL, 2: Mode.LAND, 3: Mode.RTL, 4: Mode.BRAKE, 5: Mode.RTL,
                 6: Mode.BRAKE}  # FENCE_ACTION -> the mode a breach switches to (0: report)
FENCE_VERTEX = {mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
                mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False}
FENCE_CIRCLES = {mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: True,
                 mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: False}
FENCE_COMMANDS = {*FENCE_VERTEX, *FENCE_CIRCLES, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT}


def fence_item_problem(item: MissionItem) -> int | None:
    """The MAV_MISSION_RESULT that rejects a fence item on upload, or None."""
    if item.command not in FENCE_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.frame not in GLOBAL_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if item.command in FENCE_VERTEX and not (math.isfinite(item.param1) and item.param1 >= 3):
        return mavlink.MAV_MISSION_INVALID_PARAM1
    if item.command in FENCE_CIRCLES and not (math.isfinite(item.param1) and item.param1 > 0):
        return mavlink.MAV_MISSION_INVALID_PARAM1
    if abs(item.x) > 90 * 10**7:
        return mavlink.MAV_MISSION_INVALID_PARAM5_X
    if abs(item.y) > 180 * 10**7:
        return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    return None


@dataclass(frozen=True)
class FenceZone:
    """One polygon or circle of the fence, in ENU metres about home."""

    name: str
    inclusion: bool
    polygon: shapely.Polygon

    def breached(self, east: float, north: float, margin: float = 0.0) -> bool:
        """Outside an inclusion zone, or inside an exclusion zone (grown by `margin`)."""
        here = shapely.Point(east, north)
        if self.inclusion:
            return not self.polygon.buffer(-margin).contains(here)
        return self.polygon.buffer(margin).contains(here)


def fence_zones(items: list[MissionItem], frame: LocalFrame, home_alt: float) -> list[FenceZone]:
    """The zones of a fence upload; Refused when a polygon's vertex count does not add up."""
    zones, n = [], 0
    while n < len(items):
        item = items[n]
        if item.command in FENCE_CIRCLES:
            east, north, _ = frame.to_enu(item.x / 1e7, item.y / 1e7, home_alt)
            zones.append(FenceZone(f"circle {n}", FENCE_CIRCLES[item.command],
                                   shapely.Point(east, north).buffer(item.param1)))
            n += 1
        elif item.command in FENCE_VERTEX:
            count = int(item.param1)
            vertices = items[n:n + count]
            if len(vertices) < count or any(v.command != item.command or int(v.param1) != count
                                            for v in vertices):
                raise Refused(f"Fence: polygon at item {n} does not have its {count} vertices")
            ring = [frame.to_enu(v.x / 1e7, v.y / 1e7, home_alt)[:2] for v in vertices]
            kind = "inclusion" if FENCE_VERTEX[item.command] else "exclusion"
            zones.append(FenceZone(f"polygon {kind} {n}", FENCE_VERTEX[item.command],
                                   shapely.Polygon(ring)))
            n += count
        else:  # the return point: where a breach RTL goes (not simulated: home)
            n += 1
    return zones


@dataclass(frozen=True)
class FlightParams:
    """Airframe and autopilot settings (ArduCopter defaults where one exists)."""

    cruise_speed: float = 10.0  # WPNAV_SPEED, m/s
    climb_rate: float = 2.5  # WPNAV_SPEED_UP, m/s
    descent_rate: float = 1.5  # WPNAV_SPEED_DN, m/s
    land_speed: float = 0.5  # LAND_SPEED, m/s
    acceleration: float = 2.5  # WPNAV_ACCEL, m/s^2 (also used vertically)
    acceptance_radius: float = 2.0  # WPNAV_RADIUS, m
    rtl_altitude: float = 15.0  # RTL_ALT, m above home
    battery_capacity: float = 5000.0  # mAh
    low_battery: float = 20.0  # percent: RTL
    critical_battery: float = 10.0  # percent: LAND
    geofence_radius: float = 300.0  # FENCE_RADIUS, m around home (circle fence)
    geofence_altitude: float = 100.0  # FENCE_ALT_MAX, m above home (altitude fence)
    fence_enabled: bool = False  # FENCE_ENABLE (MAV_CMD_DO_FENCE_ENABLE switches it too)
    fence_type: int = FENCE_ALT_MAX | FENCE_CIRCLE | FENCE_POLYGON  # FENCE_TYPE bits
    fence_action: int = 1  # FENCE_ACTION: 0 report, 1 RTL, 2 land, 3/5 (Smart)RTL, 4 brake
    fence_margin: float = 2.0  # FENCE_MARGIN, m: arming refused this close to a fence
    arming_check: int = 1  # ARMING_CHECK: 0 skips the pre-arm checks
    gps_delay: float = 1.5  # simulated seconds from boot to a 3D fix
    disarm_delay: float = 0.0  # simulated seconds landed and idle before auto-disarm, 0 = never


@dataclass
class Leg:
    """One straight segment of motion: to (east, north, up), or down to the ground if `land`."""

    east: float
    north: float
    up: float
    land: bool = False


@dataclass
class Vehicle:
    """The quadrotor's whole state; `step(dt)` advances it by dt simulated seconds."""

    home: tuple[float, float, float]  # lat, lon, alt AMSL
    params: FlightParams = field(default_factory=FlightParams)
    time: float = 0.0
    mode: Mode = Mode.STABILIZE
    armed: bool = False
    landed: bool = True
    position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # ENU about home
    velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # ENU m/s
    accel: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw: float = 0.0  # radians, clockwise from north
    mission: list[MissionItem] = field(default_factory=list)  # index = seq; [0] is home
    current: int = 0  # mission seq being flown (0: not started)
    mission_running: bool = False
    mission_complete: bool = False
    battery_used: float = 0.0  # mAh
    speed: float = 0.0  # horizontal speed limit now (DO_CHANGE_SPEED), m/s
    events: list[Event] = field(default_factory=list)
    _legs: list[Leg] = field(default_factory=list)
    _hold: Leg | None = None  # where to stay when no legs are left
    _hold_until: float | None = None
    _arrived: bool = False
    _jumps_run: dict[int, int] = field(default_factory=dict)  # DO_JUMP seq -> times jumped
    _idle_since: float = 0.0
    _battery_failsafe: int = 0  # 0 none, 1 low (RTL), 2 critical (LAND)
    _fence_breached: bool = False
    fence: list[MissionItem] = field(default_factory=list)  # MAV_MISSION_TYPE_FENCE items
    fence_enabled: bool = False  # now (FENCE_ENABLE at boot, then DO_FENCE_ENABLE)
    starts_mission_on_ground: bool = False  # PX4: armed on the ground, AUTO takes off
    fence_on_upload: bool = False  # PX4: an uploaded fence is enforced at once
    _zones: list[FenceZone] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.frame = LocalFrame(*self.home)
        self.speed = self.params.cruise_speed
        self.fence_enabled = self.params.fence_enabled
        self.mission = [self.home_item()]

    # ----- what the vehicle reports -----
    @property
    def has_position(self) -> bool:
        return self.time >= self.params.gps_delay

    @property
    def geodetic(self) -> tuple[float, float, float]:
        """Current (lat, lon, alt AMSL)."""
        lat, lon, _ = self.frame.to_geodetic(self.position[0], self.position[1], 0.0)
        return lat, lon, self.home[2] + self.position[2]

    @property
    def battery_remaining(self) -> float:
        return max(0.0, 100.0 * (1.0 - self.battery_used / self.params.battery_capacity))

    @property
    def battery_voltage(self) -> float:
        """A 4S pack: 16.8 V full, 14.0 V empty."""
        return 14.0 + 2.8 * self.battery_remaining / 100.0

    @property
    def battery_current(self) -> float:
        """Amps drawn: avionics idle, hover plus a share for speed when flying."""
        if self.landed:
            return 0.5
        return 14.0 + 0.4 * math.hypot(self.velocity[0], self.velocity[1])

    @property
    def landed_state(self) -> int:
        if self.landed:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self._legs and self._legs[0].land:
            return mavlink.MAV_LANDED_STATE_LANDING
        if self.position[2] < 1.0 and self.velocity[2] > 0.1:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        return mavlink.MAV_LANDED_STATE_IN_AIR

    @property
    def attitude(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) radians: tilt to produce the acceleration and overcome drag."""
        drag = 0.02 * GRAVITY
        ae = self.accel[0] + drag * self.velocity[0]
        an = self.accel[1] + drag * self.velocity[1]
        forward = an * math.cos(self.yaw) + ae * math.sin(self.yaw)
        right = -an * math.sin(self.yaw) + ae * math.cos(self.yaw)
        return math.atan2(right, GRAVITY), -math.atan2(forward, GRAVITY), self.yaw

    def home_item(self) -> MissionItem:
        """Mission item 0 as ArduPilot reports it: home, absolute altitude."""
        return MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL,
                           x=round(self.home[0] * 1e7), y=round(self.home[1] * 1e7),
                           z=self.home[2])

    def drain_events(self) -> list[Event]:
        events, self.events = self.events, []
        return events

    def say(self, severity: int, text: str) -> None:
        self.events.append(Event("text", (severity, text)))

    # ----- commands -----
    def arm(self) -> None:
        if self.armed:
            return
        checks = self.params.arming_check != 0
        if checks and not self.has_position:
            raise Refused("PreArm: Need 3D Fix", mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
        if self.mode not in ARMABLE:
            raise Refused("Arm: Mode not armable")
        if checks and self.battery_remaining <= self.params.critical_battery:
            raise Refused("PreArm: Battery below minimum")
        if checks and self.fence_enabled and self.fence_breaches(self.params.fence_margin):
            raise Refused("PreArm: Fence: vehicle outside fence")
        self.armed = True
        self._idle_since = self.time
        self.say(mavlink.MAV_SEVERITY_INFO, "Arming motors")

    def disarm(self, force: bool = False) -> None:
        if not self.armed:
            return
        if not self.landed and not force:
            raise Refused("Disarm: vehicle is flying (force with param2=21196)")
        if not self.landed:
            self.say(mavlink.MAV_SEVERITY_CRITICAL, "Crash: motors stopped in flight")
            self._touch_down()
        self.armed = False
        self._legs.clear()
        self.mission_running = False
        self.say(mavlink.MAV_SEVERITY_INFO, "Disarming motors")

    def set_mode(self, mode: Mode) -> None:
        """Switch flight mode with ArduCopter's entry checks."""
        if mode in NEEDS_POSITION and not self.has_position:
            raise Refused(f"Mode change to {mode.name} failed: requires position",
                          mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
        if mode == Mode.AUTO:
            self._check_mission_startable()
        self.mode = mode
        self._hold_until = None
        if mode == Mode.AUTO:
            self.mission_running = False
            if not self.landed or (self.armed and self.starts_mission_on_ground):
                self._run_mission()
        elif self.landed:  # RTL and LAND stay on the ground; LAND disarms there
            self._hold_here()
            if mode == Mode.LAND and self.armed:
                self.disarm()
        elif mode == Mode.RTL:
            self._legs = self._rtl_legs()
        elif mode == Mode.LAND:
            self._legs = [Leg(self.position[0], self.position[1], 0.0, land=True)]
        else:
            self._hold_here()

    def takeoff(self, altitude: float) -> None:
        """GUIDED (or LOITER) user takeoff to `altitude` metres above home."""
        if not self.armed:
            raise Refused("Takeoff: arm motors first")
        if self.mode not in USER_TAKEOFF:
            raise Refused(f"Takeoff: not supported in {self.mode.name}, use GUIDED")
        if not self.landed:
            raise Refused("Takeoff: already flying")
        if not altitude > 0:
            raise Refused("Takeoff: altitude must be above 0 m")
        self._legs = [Leg(self.position[0], self.position[1], altitude)]

    def start_mission(self, first: int = 0) -> None:
        """MISSION_START: switch to AUTO and fly the mission from `first` (or the current item)."""
        if first and not 0 < first < len(self.mission):
            raise Refused(f"Mission start: no item {first}")
        if not self.armed:
            raise Refused("Mission start: arm motors first")
        self._check_mission_startable()
        if first:
            self.current = first
            self.mission_complete = False
        if self.mode != Mode.AUTO:
            self.set_mode(Mode.AUTO)
        if not self.mission_running:
            self._run_mission()

    def set_current(self, seq: int) -> None:
        """MISSION_SET_CURRENT: fly to `seq` next (now, if the mission is running). Like
        ArduPilot's set_current_cmd, seq 0 or a completed mission restarts the jump counts."""
        if not 0 <= seq < len(self.mission):
            raise Refused(f"Mission: no item {seq} (have {len(self.mission) - 1})")
        if seq == 0 or self.mission_complete:
            self._jumps_run.clear()
        self.current = max(seq, 1) if len(self.mission) > 1 else 0
        self.mission_complete = False
        if self.mission_running:
            self._begin_item()
        self.events.append(Event("current", self.current))

    def set_speed(self, speed: float) -> None:
        if speed > 0:
            self.speed = speed

    def replace_mission(self, items: list[MissionItem]) -> None:
        """Store an uploaded mission (item 0 is the home placeholder); a running mission
        goes on at the same index with the new items, as ArduPilot's does."""
        self.mission = [self.home_item()] + list(items[1:])
        self.mission_complete = False
        self._jumps_run.clear()
        if self.mission_running:
            if self.current < len(self.mission):
                self._begin_item()
            else:
                self._finish_mission()
        else:
            self.current = 0
        self.events.append(Event("current", self.current))

    def clear_mission(self) -> None:
        if self.mission_running:
            raise Refused("Mission: cannot clear while it runs")
        self.replace_mission([])

    # ----- simulation -----
    def step(self, dt: float) -> None:
        """Advance the simulation by dt simulated seconds in fixed physics steps."""
        while dt > 1e-9:
            h = min(dt, PHYSICS_STEP)
            self._advance(h)
            dt -= h

    def _advance(self, dt: float) -> None:
        had_position = self.has_position
        self.time += dt
        if self.has_position and not had_position:
            self.say(mavlink.MAV_SEVERITY_INFO, "GPS 1: detected as u-blox, 3D fix")
            self.events.append(Event("home"))
        self.battery_used += self.battery_current * dt / 3.6
        self._check_failsafes()
        self._fly(dt)
        if self.mode == Mode.AUTO and self.mission_running:
            self._verify_item()
        self._check_auto_disarm()

    def _check_failsafes(self) -> None:
        if not self.armed or self.landed:
            return
        level = 2 if self.battery_remaining <= self.params.critical_battery else \
            1 if self.battery_remaining <= self.params.low_battery else 0
        if level > self._battery_failsafe:
            self._battery_failsafe = level
            if level == 2:
                self.say(mavlink.MAV_SEVERITY_CRITICAL, "Battery 1 is critical: LAND")
                self._failsafe_to(Mode.LAND)
            else:
                self.say(mavlink.MAV_SEVERITY_WARNING, "Battery 1 is low: RTL")
                self._failsafe_to(Mode.RTL)
        breaches = self.fence_breaches() if self.fence_enabled else []
        if breaches and not self._fence_breached and self.mode not in (Mode.RTL, Mode.LAND):
            action = FENCE_ACTIONS.get(self.params.fence_action)
            self.say(mavlink.MAV_SEVERITY_CRITICAL, f"Fence breached: {', '.join(breaches)}, "
                     f"{action.name if action else 'report'}")
            if action is not None:
                self._failsafe_to(action)
        self._fence_breached = bool(breaches)

    # ----- fences (AC_Fence) -----
    def fence_breaches(self, margin: float = 0.0) -> list[str]:
        """The enabled fences the vehicle is outside of (or `margin` metres from leaving)."""
        p, found = self.params, []
        east, north, up = self.position
        if p.fence_type & FENCE_ALT_MAX and up > p.geofence_altitude - margin:
            found.append("altitude")
        if p.fence_type & FENCE_CIRCLE and math.hypot(east, north) > p.geofence_radius - margin:
            found.append("circle")
        if p.fence_type & FENCE_POLYGON:
            found.extend(zone.name for zone in self._zones if zone.breached(east, north, margin))
        return found

    @property
    def fence_present(self) -> bool:
        """Some fence is configured (SYS_STATUS geofence 'present' bit)."""
        types = self.params.fence_type
        return bool(types & (FENCE_ALT_MAX | FENCE_CIRCLE) or (types & FENCE_POLYGON
                                                               and self._zones))

    @property
    def fence_healthy(self) -> bool:
        return not self._fence_breached

    def replace_fence(self, items: list[MissionItem]) -> None:
        """Store an uploaded fence; Refused when its polygons do not add up."""
        self._zones = fence_zones(items, self.frame, self.home[2])
        self.fence = list(items)
        self._fence_breached = False
        if self.fence_on_upload:
            self.fence_enabled = bool(items)

    def enable_fence(self, how: int) -> None:
        """MAV_CMD_DO_FENCE_ENABLE: 0 disables, 1 enables (2, floor only, is not simulated)."""
        if how not in (0, 1):
            raise Refused("Fence: only enable (1) and disable (0) are simulated",
                          mavlink.MAV_RESULT_UNSUPPORTED)
        self.fence_enabled = bool(how)
        if not how:
            self._fence_breached = False
        self.say(mavlink.MAV_SEVERITY_INFO, f"Fence {'enabled' if how else 'disabled'}")

    def set_params(self, params: FlightParams) -> None:
        """New parameters (PARAM_SET): they apply from now on."""
        if params.cruise_speed != self.params.cruise_speed:
            self.speed = params.cruise_speed
        if params.fence_enabled != self.params.fence_enabled:
            self.fence_enabled = params.fence_enabled
        self.params = params

    def _failsafe_to(self, mode: Mode) -> None:
        self.mission_running = False
        self.set_mode(mode)

    def _check_auto_disarm(self) -> None:
        if not (self.armed and self.landed) or self._legs:
            self._idle_since = self.time
            return
        delay = self.params.disarm_delay
        if delay > 0 and self.time - self._idle_since >= delay:
            self.say(mavlink.MAV_SEVERITY_INFO, "Auto disarm: landed and idle")
            self.disarm()

    def _fly(self, dt: float) -> None:
        """Kinematics: velocity chases the leg's desired velocity within acceleration limits."""
        leg = self._legs[0] if self._legs else None
        if self.landed and not (self.armed and leg and not leg.land and leg.up > 0.05):
            self.velocity = [0.0, 0.0, 0.0]
            self.accel = [0.0, 0.0, 0.0]
            if leg and leg.land:
                self._complete_leg()
            return
        self.landed = False
        target = leg or self._hold or Leg(*self.position)
        desired = self._desired_velocity(target)
        p = self.params
        dv = [d - v for d, v in zip(desired, self.velocity)]
        horizontal = math.hypot(dv[0], dv[1])
        scale = min(1.0, p.acceleration * dt / horizontal) if horizontal > 0 else 0.0
        dv[0] *= scale
        dv[1] *= scale
        dv[2] = max(-p.acceleration * dt, min(p.acceleration * dt, dv[2]))
        self.accel = [d / dt for d in dv]
        self.velocity = [v + d for v, d in zip(self.velocity, dv)]
        self.position = [x + v * dt for x, v in zip(self.position, self.velocity)]
        if math.hypot(self.velocity[0], self.velocity[1]) > 0.5:
            self.yaw = math.atan2(self.velocity[0], self.velocity[1])
        if self.position[2] <= 0.0 and self.velocity[2] <= 0.0:
            self._touch_down()
            if leg and leg.land:
                self._complete_leg()
        elif leg and not leg.land and self._distance_to(leg) < self._acceptance_radius():
            self._complete_leg()

    def _desired_velocity(self, leg: Leg) -> list[float]:
        p = self.params
        de, dn = leg.east - self.position[0], leg.north - self.position[1]
        dist = math.hypot(de, dn)
        speed = min(self.speed, math.sqrt(2.0 * p.acceleration * dist))
        ve, vn = (de / dist * speed, dn / dist * speed) if dist > 1e-6 else (0.0, 0.0)
        if leg.land:
            if dist > self._acceptance_radius():
                return [ve, vn, 0.0]  # arrive first, then descend
            rate = p.descent_rate if self.position[2] > LAND_SLOWDOWN_ALTITUDE else p.land_speed
            return [ve, vn, -rate]
        dz = leg.up - self.position[2]
        vz = math.copysign(min(math.sqrt(2.0 * p.acceleration * abs(dz)), abs(dz) * 2.0), dz)
        return [ve, vn, max(-p.descent_rate, min(p.climb_rate, vz))]

    def _distance_to(self, leg: Leg) -> float:
        return math.dist(self.position, (leg.east, leg.north, leg.up))

    def _acceptance_radius(self) -> float:
        item = self._current_item()
        if item is not None and item.command == mavlink.MAV_CMD_NAV_WAYPOINT and item.param2 > 0:
            return item.param2
        return self.params.acceptance_radius

    def _touch_down(self) -> None:
        self.position[2] = 0.0
        self.velocity = [0.0, 0.0, 0.0]
        self.landed = True
        self._hold = None

    def _complete_leg(self) -> None:
        leg = self._legs.pop(0)
        self._hold = None if leg.land else leg
        if leg.land and self.armed:
            self.say(mavlink.MAV_SEVERITY_INFO, "Land complete")
            if self.mode == Mode.AUTO and self.mission_running:
                return  # the mission item decides what comes next
            self.disarm()

    def _hold_here(self) -> None:
        self._legs = []
        self._hold = None if self.landed else Leg(*self.position)

    def _rtl_legs(self) -> list[Leg]:
        up = max(self.position[2], self.params.rtl_altitude)
        return [Leg(self.position[0], self.position[1], up), Leg(0.0, 0.0, up),
                Leg(0.0, 0.0, 0.0, land=True)]

    # ----- mission execution (AUTO) -----
    def _current_item(self) -> MissionItem | None:
        if self.mode == Mode.AUTO and self.mission_running and 0 < self.current < len(self.mission):
            return self.mission[self.current]
        return None

    def _first_nav_item(self) -> MissionItem | None:
        return next((m for m in self.mission[1:] if m.command in NAV_COMMANDS), None)

    def _check_mission_startable(self) -> None:
        if len(self.mission) < 2:
            raise Refused("Auto: no mission loaded")
        first = self._first_nav_item()
        if self.armed and self.landed and (
                first is None or first.command != mavlink.MAV_CMD_NAV_TAKEOFF):
            raise Refused("Auto: Missing Takeoff Cmd")

    def _run_mission(self) -> None:
        if self.mission_complete or self.current < 1:
            self.current = 1
            self._jumps_run.clear()  # AP_Mission::start() resets the jump tracking
        self.mission_complete = False
        self.mission_running = True
        self._begin_item()
        self.events.append(Event("current", self.current))

    def _begin_item(self) -> None:
        """Set up the legs for the current item; non-navigation items run at once."""
        jumps = 0
        while self.current < len(self.mission):
            item = self.mission[self.current]
            self._hold_until = None
            self._arrived = False
            if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
                self.set_speed(item.param2)
                self.current += 1
                continue
            if item.command == mavlink.MAV_CMD_DO_JUMP:
                jumps += 1
                target = self._jump(item, jumps)
                if target is None:
                    break
                self.current = target
                continue
            self._legs = self._item_legs(item)
            return
        self._finish_mission()

    def _jump(self, item: MissionItem, chained: int) -> int | None:
        """Where a DO_JUMP sends the mission, as AP_Mission::get_next_cmd decides: to its
        target while it has repeats left (param2; -1 = forever), counting each jump, else on to
        the next item; None (the mission ends) for a target outside the mission or item 0, or
        past MAX_JUMPS_PER_ADVANCE jumps in a row without a navigation item."""
        target, repeats = int(item.param1), int(item.param2)
        if chained > MAX_JUMPS_PER_ADVANCE or not 0 < target < len(self.mission):
            return None
        if repeats == JUMP_FOREVER:
            return target
        done = self._jumps_run.get(self.current, 0)
        if done >= repeats:
            return self.current + 1
        self._jumps_run[self.current] = done + 1
        self.say(mavlink.MAV_SEVERITY_INFO, f"Mission: {self.current} Jump {done + 1}/{repeats}")
        return target

    def _item_legs(self, item: MissionItem) -> list[Leg]:
        here = self.position
        if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._rtl_legs()
        if item.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return [Leg(here[0], here[1], max(self._item_altitude(item), here[2]))]
        east, north = self._item_east_north(item)
        if item.command == mavlink.MAV_CMD_NAV_LAND:
            return [Leg(east, north, 0.0, land=True)]
        return [Leg(east, north, self._item_altitude(item))]

    def _item_east_north(self, item: MissionItem) -> tuple[float, float]:
        if not item.has_location:
            return self.position[0], self.position[1]
        east, north, _ = self.frame.to_enu(item.x / 1e7, item.y / 1e7, self.home[2])
        return east, north

    def _item_altitude(self, item: MissionItem) -> float:
        """Item altitude as metres above home."""
        return item.z - self.home[2] if item.frame in ABSOLUTE_FRAMES else item.z

    def _verify_item(self) -> None:
        """Advance the mission when the current item is done (ArduCopter's verify step)."""
        item = self._current_item()
        if item is None or self._legs:
            return
        if item.command in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH):
            self._reached()
            self._finish_mission()
            self.disarm()
            return
        if not self._arrived:
            self._reached()
            hold = item.param1 if item.command in (
                mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME) else 0.0
            self._hold_until = self.time + max(0.0, hold)
        if self.time + 1e-9 >= (self._hold_until or 0.0):
            self.current += 1
            if self.current < len(self.mission):
                self._begin_item()
                self.events.append(Event("current", self.current))
            else:
                self._finish_mission()

    def _reached(self) -> None:
        self._arrived = True
        self.events.append(Event("reached", self.current))
        self.say(mavlink.MAV_SEVERITY_INFO, f"Reached command #{self.current}")

    def _finish_mission(self) -> None:
        self.current = min(self.current, len(self.mission) - 1)
        self.mission_running = False
        self.mission_complete = True
        self._hold_here()
        self.say(mavlink.MAV_SEVERITY_INFO, "Mission complete")
