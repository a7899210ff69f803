"""Plans to MAVLink mission items, and QGroundControl .plan files to and from them.

A mission is the list an autopilot stores: item 0 is home (ArduPilot overwrites it with the
vehicle's own home, so we only send a placeholder), then NAV_TAKEOFF, one NAV_WAYPOINT per kept
path point, and a final LAND or RTL. A looping mission (a patrol: the planner's lasso) flies its
way in and one lap, the lap ending on a waypoint at the lap's first position, then a DO_JUMP to
the lap's second waypoint repeated laps - 1 times (-1: forever), then the final LAND or RTL; so
a lap ends at each arrival on that closing waypoint. Positions travel as
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT with latitude/longitude in degE7 integers, the precision the
mission protocol's _INT messages carry.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Sequence

from osm_map_server.geodesy import LocalFrame
from osm_map_server.safe_json import PayloadError, read_json

# MAVLink numbers used here (common.xml); named so the code reads as the spec does.
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_JUMP = 177
YAW_UNCHANGED = math.nan  # NAV_* param4: NaN keeps the vehicle's yaw behaviour
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_FRAME_GLOBAL_TERRAIN_ALT_INT = 11

END_ACTIONS = {"land": MAV_CMD_NAV_LAND, "rtl": MAV_CMD_NAV_RETURN_TO_LAUNCH}
NAV_COMMANDS = {MAV_CMD_NAV_WAYPOINT: "WAYPOINT", MAV_CMD_NAV_TAKEOFF: "TAKEOFF",
                MAV_CMD_NAV_LAND: "LAND", MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL"}
COMMAND_NAMES = {**NAV_COMMANDS, MAV_CMD_DO_JUMP: "DO_JUMP"}
FOREVER = -1  # DO_JUMP's repeat count for "until the mission is stopped" (ArduPilot's too)
# The _INT frames and their float twins mean the same thing; ArduPilot answers a download
# with the float frame numbers whatever was uploaded, so comparisons go through this map.
_FRAME_FAMILY = {MAV_FRAME_GLOBAL_INT: MAV_FRAME_GLOBAL,
                 MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: MAV_FRAME_GLOBAL_TERRAIN_ALT}
_TO_INT_FRAME = {v: k for k, v in _FRAME_FAMILY.items()}


class MissionFormatError(ValueError):
    """A waypoint list or .plan file that cannot become a mission; the message says why."""


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT: x/y are degE7 latitude/longitude for global frames."""

    seq: int
    command: int
    frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    x: int = 0
    y: int = 0
    z: float = 0.0
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    autocontinue: int = 1

    @property
    def lat(self) -> float:
        return self.x / 1e7

    @property
    def lon(self) -> float:
        return self.y / 1e7

    @property
    def name(self) -> str:
        return COMMAND_NAMES.get(self.command, f"CMD_{self.command}")

    def same_as(self, other: MissionItem, alt_tolerance: float = 0.05) -> bool:
        """Equal as an autopilot stores it: command, frame family, position (1 degE7, 5 cm),
        and a DO_JUMP's target and repeat count.

        Other parameters are not compared: ArduPilot repacks them (e.g. drops a waypoint's
        yaw)."""
        return (self.seq == other.seq and self.command == other.command
                and frame_family(self.frame) == frame_family(other.frame)
                and abs(self.x - other.x) <= 1 and abs(self.y - other.y) <= 1
                and abs(self.z - other.z) <= alt_tolerance
                and (self.command != MAV_CMD_DO_JUMP
                     or (self.param1, self.param2) == (other.param1, other.param2)))


def frame_family(frame: int) -> int:
    """The float-frame twin of an _INT frame (identity for the others)."""
    return _FRAME_FAMILY.get(frame, frame)


def int_frame(frame: int) -> int:
    """The _INT twin of a global float frame (identity for the others)."""
    return _TO_INT_FRAME.get(frame, frame)


def to_deg_e7(degrees: float) -> int:
    return int(round(degrees * 1e7))


@dataclass(frozen=True)
class Loop:
    """A looping mission's lap: `first` is the seq of the lap's first waypoint, `end` that of
    the closing waypoint (back at the first's position; each arrival there ends a lap), `laps`
    how many are flown (-1: until the mission is stopped)."""

    first: int
    end: int
    laps: int


@dataclass
class Mission:
    """Items as uploaded, plus the landmark each landmark waypoint stands for.

    ArduPilot numbers home as item 0 (`has_home_item`); PX4 starts the mission at item 0
    (`for_autopilot` converts between the two)."""

    items: list[MissionItem]
    home: tuple[float, float, float]  # lat, lon, alt (AMSL metres; 0 when unknown)
    landmarks: dict[int, str] = field(default_factory=dict)  # item seq -> landmark name
    has_home_item: bool = True

    @property
    def flown(self) -> list[MissionItem]:
        """The items the vehicle flies (all but ArduPilot's home)."""
        return self.items[1:] if self.has_home_item else list(self.items)

    @property
    def first_flown_seq(self) -> int:
        return 1 if self.has_home_item else 0

    @property
    def loop(self) -> Loop | None:
        """The lap of a mission whose DO_JUMP goes back to the waypoint after a lap's start."""
        for item in self.items[1:]:
            if item.command == MAV_CMD_DO_JUMP and 1 < item.param1 < item.seq:
                repeats = int(item.param2)
                return Loop(int(item.param1) - 1, item.seq - 1,
                            FOREVER if repeats < 0 else repeats + 1)
        return None

    @property
    def waypoint_count(self) -> int:
        return sum(1 for item in self.flown if item.command == MAV_CMD_NAV_WAYPOINT)

    @property
    def last_seq(self) -> int:
        return self.items[-1].seq

    @property
    def first_seq_after_takeoff(self) -> int:
        """Where a vehicle already in the air starts: past home and any NAV_TAKEOFF."""
        for item in self.flown:
            if item.command != MAV_CMD_NAV_TAKEOFF:
                return item.seq
        return self.first_flown_seq

    @property
    def takeoff_altitude(self) -> float:
        """The NAV_TAKEOFF altitude, else the highest item (a .plan without a take-off)."""
        for item in self.flown:
            if item.command == MAV_CMD_NAV_TAKEOFF:
                return item.z
        return max((item.z for item in self.flown), default=10.0) or 10.0

    def for_autopilot(self, home_is_item_0: bool) -> Mission:
        """This mission numbered the way the autopilot numbers it: with or without a home
        item 0. Item numbers held elsewhere (landmarks, DO_JUMP targets) move with it."""
        if home_is_item_0 == self.has_home_item:
            return self
        if home_is_item_0:
            hx, hy = to_deg_e7(self.home[0]), to_deg_e7(self.home[1])
            head = [MissionItem(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_INT, hx, hy,
                                self.home[2])]
            shift, body = 1, self.items
        else:
            head, shift, body = [], -1, self.items[1:]
        items = head + [replace(item, seq=item.seq + shift,
                                param1=item.param1 + shift
                                if item.command == MAV_CMD_DO_JUMP else item.param1)
                        for item in body]
        return Mission(items, self.home, {seq + shift: name for seq, name in
                                          self.landmarks.items()}, home_is_item_0)


def thin_collinear(points: Sequence[tuple[float, float]], keep: Iterable[int] = (),
                   tolerance: float = 1.0) -> list[int]:
    """Indices of the points worth flying to: the ends, every index in `keep` (landmarks), and
    every point where the path bends by more than `tolerance` metres off the straight line
    between its kept neighbours. Consecutive duplicates collapse onto the first."""
    if len(points) <= 2:
        return list(range(len(points)))
    must = set(keep) | {0, len(points) - 1}
    kept = [0]
    for i in range(1, len(points) - 1):
        if i in must:
            kept.append(i)
            continue
        anchor, here, ahead = points[kept[-1]], points[i], points[i + 1]
        if _distance_to_segment(here, anchor, ahead) > tolerance:
            kept.append(i)
    kept.append(len(points) - 1)
    return [i for n, i in enumerate(kept)
            if n == 0 or i in must or points[i] != points[kept[n - 1]]]


def _distance_to_segment(p: tuple[float, float], a: tuple[float, float],
                         b: tuple[float, float]) -> float:
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / length2))
    return math.hypot(px - (ax + t * dx), py - (ay + t * dy))


def build_mission(waypoints: Sequence[tuple[float, float]], altitude: float,
                  end_action: str = "land", home: tuple[float, float, float] | None = None,
                  landmarks: dict[int, str] | None = None,
                  lap: tuple[int, int] | None = None) -> Mission:
    """Mission items for lat/lon waypoints flown at `altitude` metres above home.

    `landmarks` maps waypoint index -> landmark name (kept on the matching item seq). `lap` =
    (index of the lap's first waypoint, laps) makes a looping mission: the waypoints from that
    index on are one lap, the last back at the first's position (see the module docstring)."""
    if not waypoints:
        raise MissionFormatError("a mission needs at least one waypoint")
    if lap is not None:
        first, laps = lap
        if not 0 <= first < len(waypoints) - 2 or waypoints[first] != waypoints[-1]:
            raise MissionFormatError("a lap needs a waypoint between its first one and its "
                                     "closing one, at the first one's position")
        if laps == 0 or laps < FOREVER:
            raise MissionFormatError(f"laps must be -1 (until stopped) or at least 1, got {laps}")
    if not 0 < altitude <= 10_000:
        raise MissionFormatError(f"altitude must be in (0, 10000] m, got {altitude}")
    if end_action not in END_ACTIONS:
        raise MissionFormatError(f"end action must be one of {sorted(END_ACTIONS)}, "
                                 f"got {end_action!r}")
    for lat, lon in waypoints:
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise MissionFormatError(f"waypoint ({lat}, {lon}) is not a latitude/longitude")
    home = home or (waypoints[0][0], waypoints[0][1], 0.0)
    hx, hy = to_deg_e7(home[0]), to_deg_e7(home[1])
    # param4 (yaw) NaN: keep the autopilot's heading mode (0 would face north on PX4).
    items = [MissionItem(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_INT, hx, hy, home[2]),
             MissionItem(1, MAV_CMD_NAV_TAKEOFF, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, hx, hy,
                         altitude, param4=YAW_UNCHANGED)]
    first_wp = len(items)
    for lat, lon in waypoints:
        items.append(MissionItem(len(items), MAV_CMD_NAV_WAYPOINT,
                                 MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, to_deg_e7(lat),
                                 to_deg_e7(lon), altitude, param4=YAW_UNCHANGED))
    last = items[-1]
    if lap is not None:  # back to the lap's second waypoint: the closing one stands for its first
        items.append(MissionItem(len(items), MAV_CMD_DO_JUMP, MAV_FRAME_MISSION,
                                 param1=float(first_wp + lap[0] + 1),
                                 param2=float(lap[1] - 1 if lap[1] > 0 else FOREVER)))
    if END_ACTIONS[end_action] == MAV_CMD_NAV_LAND:
        items.append(MissionItem(len(items), MAV_CMD_NAV_LAND, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                 last.x, last.y, 0.0, param4=YAW_UNCHANGED))
    else:
        items.append(MissionItem(len(items), MAV_CMD_NAV_RETURN_TO_LAUNCH,
                                 MAV_FRAME_GLOBAL_RELATIVE_ALT_INT))
    return Mission(items=items, home=home,
                   landmarks={first_wp + i: name for i, name in (landmarks or {}).items()})


def mission_from_path(points_enu: Sequence[tuple[float, float]], frame: LocalFrame,
                      altitude: float, end_action: str = "land",
                      landmarks: dict[int, str] | None = None, thin_tolerance: float = 1.0,
                      home: tuple[float, float, float] | None = None,
                      lap: tuple[int, int] | None = None) -> Mission:
    """A mission from path points in the map's ENU frame: thin collinear points (never a
    landmark's, nor a lap's first), convert to lat/lon through the map's LocalFrame, build the
    items. `lap` = (index of the lap's first point, laps), as in build_mission."""
    landmarks = landmarks or {}
    keep = set(landmarks) | ({lap[0]} if lap else set())
    kept = thin_collinear(points_enu, keep=keep, tolerance=thin_tolerance)
    waypoints = [frame.to_geodetic(*points_enu[i])[:2] for i in kept]
    if lap is not None:
        waypoints[-1] = waypoints[kept.index(lap[0])]  # the closing point: the same position
    return build_mission(waypoints, altitude, end_action, home=home,
                         landmarks={n: landmarks[i] for n, i in enumerate(kept)
                                    if i in landmarks},
                         lap=(kept.index(lap[0]), lap[1]) if lap else None)


def waypoints_from_json(text: str) -> list[tuple[float, float]]:
    """A JSON list of [lat, lon] pairs (a third number, altitude, is ignored)."""
    try:
        data = read_json(text, "waypoints")
    except PayloadError as exc:
        raise MissionFormatError(str(exc)) from None
    if not isinstance(data, list) or not data:
        raise MissionFormatError("waypoints must be a non-empty JSON list of [lat, lon]")
    points = []
    for n, point in enumerate(data):
        if (not isinstance(point, (list, tuple)) or len(point) < 2
                or not all(isinstance(v, (int, float)) for v in point[:2])):
            raise MissionFormatError(f"waypoint {n} is {point!r}, expected [lat, lon]")
        points.append((float(point[0]), float(point[1])))
    return points


# ---- QGroundControl .plan (JSON, "fileType": "Plan", mission version 2) ----

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_QUADROTOR = 2
_POSITIONLESS = {MAV_CMD_NAV_RETURN_TO_LAUNCH}  # QGC writes these in frame 2, no altitude keys
_ALTITUDE_MODES = {MAV_FRAME_GLOBAL_RELATIVE_ALT: 1, MAV_FRAME_GLOBAL: 2,
                   MAV_FRAME_GLOBAL_TERRAIN_ALT: 3}  # QGC's AltitudeMode per frame


def _plan_item(item: MissionItem, jump_id: int) -> dict:
    """One SimpleItem the way QGroundControl writes it: NaN params as null; RTL in frame 2
    (MAV_FRAME_MISSION) with zero params and no altitude keys."""
    if item.command in _POSITIONLESS:
        return {"autoContinue": bool(item.autocontinue), "command": item.command,
                "doJumpId": jump_id, "frame": MAV_FRAME_MISSION, "params": [0] * 7,
                "type": "SimpleItem"}
    frame = frame_family(item.frame)
    global_frame = frame in _ALTITUDE_MODES
    x, y = (item.lat, item.lon) if global_frame else (float(item.x), float(item.y))
    params = [item.param1, item.param2, item.param3, item.param4, x, y, item.z]
    entry = {"autoContinue": bool(item.autocontinue), "command": item.command,
             "doJumpId": jump_id, "frame": frame,
             "params": [None if isinstance(p, float) and math.isnan(p) else p for p in params],
             "type": "SimpleItem"}
    if global_frame:
        entry.update({"AMSLAltAboveTerrain": None, "Altitude": item.z,
                      "AltitudeMode": _ALTITUDE_MODES[frame]})
    return entry


def plan_to_json(mission: Mission, cruise_speed: float = 5.0, hover_speed: float = 5.0,
                 zones: Sequence = (), firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA) -> str:
    """The mission as a QGroundControl .plan document: home goes to plannedHomePosition
    (with its AMSL altitude), items are numbered from 1 (doJumpId) as QGC numbers them,
    firmwareType is the vehicle's MAV_AUTOPILOT, and the fence zones (fence.Zone: lat/lon
    vertices, exclusion or inclusion) go to geoFence."""
    items = [_plan_item(item, n) for n, item in enumerate(mission.flown, start=1)]
    polygons = [{"inclusion": not zone.exclusion, "polygon": [list(v) for v in zone.vertices],
                 "version": 1} for zone in zones]
    plan = {
        "fileType": "Plan", "version": 1, "groundStation": "drone_bridge",
        "mission": {"version": 2, "firmwareType": firmware_type,
                    "vehicleType": MAV_TYPE_QUADROTOR, "globalPlanAltitudeMode": 1,
                    "cruiseSpeed": cruise_speed, "hoverSpeed": hover_speed,
                    "plannedHomePosition": list(mission.home), "items": items},
        "geoFence": {"version": 2, "circles": [], "polygons": polygons},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(plan, indent=2)


def plan_from_json(text: str) -> Mission:
    """A Mission from a QGroundControl .plan document (SimpleItems only)."""
    try:
        plan = read_json(text, ".plan file")
    except PayloadError as exc:
        raise MissionFormatError(str(exc)) from None
    if not isinstance(plan, dict) or plan.get("fileType") != "Plan":
        raise MissionFormatError('not a QGroundControl plan (needs "fileType": "Plan")')
    body = plan.get("mission")
    if not isinstance(body, dict) or not isinstance(body.get("items"), list):
        raise MissionFormatError('.plan has no "mission" with an "items" list')
    home = body.get("plannedHomePosition") or [0.0, 0.0, 0.0]
    if not (isinstance(home, list) and len(home) == 3):
        raise MissionFormatError('"plannedHomePosition" must be [lat, lon, alt]')
    home_t = tuple(float(v or 0.0) for v in home)
    items = [MissionItem(0, MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_INT, to_deg_e7(home_t[0]),
                         to_deg_e7(home_t[1]), home_t[2])]
    for n, raw in enumerate(body["items"]):
        if not isinstance(raw, dict) or raw.get("type") != "SimpleItem":
            kind = raw.get("complexItemType", raw.get("type")) if isinstance(raw, dict) else raw
            raise MissionFormatError(f".plan item {n} is {kind!r}; only SimpleItem is supported")
        params = raw.get("params")
        if not isinstance(params, list) or len(params) != 7 or "command" not in raw:
            raise MissionFormatError(f".plan item {n} needs a command and 7 params")
        p = [math.nan if v is None else float(v) for v in params]
        frame = int(raw.get("frame", MAV_FRAME_GLOBAL_RELATIVE_ALT))
        global_frame = frame_family(frame) in (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                               MAV_FRAME_GLOBAL_TERRAIN_ALT)
        x = to_deg_e7(p[4]) if global_frame else int(p[4])
        y = to_deg_e7(p[5]) if global_frame else int(p[5])
        items.append(MissionItem(len(items), int(raw["command"]), int_frame(frame), x, y,
                                 0.0 if math.isnan(p[6]) else p[6], p[0], p[1], p[2], p[3],
                                 int(bool(raw.get("autoContinue", True)))))
    return Mission(items=items, home=home_t)


def save_plan(mission: Mission, path: Path, zones: Sequence = (),
              firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA) -> None:
    Path(path).write_text(plan_to_json(mission, zones=zones, firmware_type=firmware_type))


def load_waypoint_file(path: Path, altitude: float, end_action: str = "land") -> Mission:
    """A mission from a .plan file (kept as planned) or a JSON [lat, lon] list (built)."""
    text = Path(path).read_text()
    if Path(path).suffix == ".plan":
        return plan_from_json(text)
    return build_mission(waypoints_from_json(text), altitude, end_action)

