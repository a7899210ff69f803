"""Avoid clauses as geofences the autopilot enforces.

Every landmark a task forbids throughout (`G !x`, ltl_planner_node.planner.avoided) becomes an
exclusion polygon: the cells labelled x, merged, grown by a margin; optionally the map's region
becomes an inclusion polygon. They travel with the mission protocol as MAV_MISSION_TYPE_FENCE
items (MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION / _INCLUSION, param1 = the polygon's vertex
count, one item per vertex, frame MAV_FRAME_GLOBAL as ArduPilot answers downloads).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import shapely
from shapely.geometry import LineString, Polygon

from drone_bridge.mission import MAV_FRAME_GLOBAL, Mission, MissionItem, to_deg_e7
from ltl_planner_node import ltl
from ltl_planner_node.planner import avoided
from osm_map_server.environment import Environment
from osm_map_server.geodesy import LocalFrame

MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
SIMPLIFY_M = 0.5  # vertices closer than this to the outline are dropped (cells have many)


class FenceError(ValueError):
    """The fence cannot be built for this mission (the message says why)."""


@dataclass(frozen=True)
class Zone:
    """One fence polygon: lat/lon vertices, what it keeps out (or in), and why."""

    vertices: list[tuple[float, float]]
    exclusion: bool
    name: str  # the landmark it keeps the vehicle off, or "map region"


def avoided_landmarks(postfix: str, env: Environment) -> list[str]:
    """The propositions of the task's top-level `G !x` clauses, in a stable order; only those
    that name cells of this map."""
    props = avoided(ltl.parse_postfix(postfix))
    on_map = {p for cell in env.graph.nodes for p in env.graph.nodes[cell]["props"]}
    return sorted(props & on_map)


def fence_zones(env: Environment, propositions: list[str], margin: float,
                inclusion: bool = False) -> list[Zone]:
    """Exclusion zones for the propositions (their cells plus `margin` metres) and, if asked,
    the map region as an inclusion zone."""
    names = env.names
    zones = []
    for prop in propositions:
        cells = [Polygon(env.graph.nodes[c]["polygon"]) for c in env.graph.nodes
                 if prop in env.graph.nodes[c]["props"]]
        area = shapely.union_all(cells).buffer(margin).simplify(SIMPLIFY_M)
        for part in getattr(area, "geoms", [area]):
            zones.append(Zone(_geodetic(env, part), True, names.get(prop, prop)))
    if inclusion and env.region:
        zones.append(Zone(_geodetic(env, Polygon(env.region)), False, "map region"))
    return zones


def _geodetic(env: Environment, polygon: Polygon) -> list[tuple[float, float]]:
    ring = list(polygon.exterior.coords)[:-1]  # the closing vertex is implicit in a fence
    return [env.frame.to_geodetic(e, n)[:2] for e, n in ring]


def check_mission_clear(mission: Mission, zones: list[Zone]) -> None:
    """FenceError naming the first leg of the mission that enters an exclusion zone (the
    vehicle would breach its own fence)."""
    points = [(item.seq, (item.lon, item.lat)) for item in mission.flown
              if (item.x, item.y) != (0, 0)]
    for zone in zones:
        if not zone.exclusion:
            continue
        area = Polygon([(lon, lat) for lat, lon in zone.vertices])
        for (a, pa), (b, pb) in zip(points, points[1:]):
            if LineString([pa, pb]).intersects(area):
                raise FenceError(f"mission leg {a}-{b} enters the fence around {zone.name}: "
                                 "lower fence_margin or check the plan")


FENCE_TYPE_ALT_MAX, FENCE_TYPE_CIRCLE = 1, 2  # ArduPilot FENCE_TYPE bits


def check_vehicle_fences(mission: Mission, home: tuple[float, float], fence_type: int,
                         radius: float, alt_max: float) -> None:
    """FenceError when the mission leaves the vehicle's own circle or altitude fence, which
    enabling the fences switches on as well (ArduCopter's FENCE_TYPE 7 has a 300 m circle):
    better said before take-off than found as a breach in flight."""
    frame = LocalFrame(home[0], home[1])
    for item in mission.flown:
        if fence_type & FENCE_TYPE_ALT_MAX and item.z > alt_max:
            raise FenceError(f"item {item.seq} at {item.z:g} m is above the vehicle's "
                             f"FENCE_ALT_MAX {alt_max:g} m")
        if fence_type & FENCE_TYPE_CIRCLE and (item.x, item.y) != (0, 0):
            east, north, _ = frame.to_enu(item.lat, item.lon)
            if math.hypot(east, north) > radius:
                raise FenceError(f"item {item.seq} lies {math.hypot(east, north):.0f} m from "
                                 f"home, outside the vehicle's circle fence (FENCE_RADIUS "
                                 f"{radius:g} m, FENCE_TYPE {fence_type}): raise FENCE_RADIUS "
                                 "or clear FENCE_TYPE's circle bit")


def fence_items(zones: list[Zone]) -> list[MissionItem]:
    """The zones as MAV_MISSION_TYPE_FENCE items, numbered from 0."""
    items = []
    for zone in zones:
        command = (MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION if zone.exclusion
                   else MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION)
        for lat, lon in zone.vertices:
            items.append(MissionItem(len(items), command, MAV_FRAME_GLOBAL, to_deg_e7(lat),
                                     to_deg_e7(lon), 0.0, float(len(zone.vertices))))
    return items
