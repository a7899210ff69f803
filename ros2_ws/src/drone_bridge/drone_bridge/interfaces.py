"""What the bridge puts on (and takes off) the wire: topic names and the JSON it speaks.

Published (std_msgs/String, JSON objects):

`/drone/status`, at 5 Hz (as are /drone/fix, NavSatFix, and /drone/pose, PoseStamped in
"map", while the link is up and the vehicle has a position):
    link          "connecting" | "connected" | "lost"
    address       the MAVLink address (pymavlink syntax)
    system_id     the vehicle's MAVLink system id (0 until one answered)
    autopilot     "ArduPilot" | "PX4" (from its HEARTBEAT), or null before the first one
    mode          flight mode name (ArduCopter: GUIDED, AUTO, RTL, LAND, ...; PX4:
                  AUTO.MISSION, AUTO.LOITER, AUTO.RTL, AUTO.LAND, ...); "UNKNOWN" while the
                  link is down
    armed         bool, or null while the link is down (unknown, not the last value heard)
    lat, lon      degrees, or null before a position (the last known one during an outage)
    alt           metres above home, or null
    fix_type      GPS fix type (0-1 none, 2 = 2D, 3 = 3D ...)
    battery       percent remaining, or null
    on_ground     bool, or null while the link is down
    age           seconds since the vehicle was last heard, or null before it ever was
    reconnects    how many times the link was re-established
    reboots       how many vehicle restarts were recognised (boot clock going back, mode reset)
    error         the last link or vehicle error, or null

`/mission/status`, on every change and at 1 Hz:
    id            the /plan/result id of the plan being flown (or "path-<sec>.<nanosec>"), or null
    state         "idle" | "waiting_for_map" | "waiting_for_link" | "uploading" | "starting" |
                  "flying" | "link_lost" | "done" | "failed" | "replaced" | "aborted"
    current_item  the vehicle's current mission item (MISSION_CURRENT), or null
    items_reached [seq, ...] in order
    total         number of mission items (ArduPilot's item 0, home, included)
    waypoints     number of NAV_WAYPOINT items
    landmarks_reached [name, ...] landmark waypoints reached, in order (a looping mission: the
                  first time each)
    lap           a looping mission's (a patrol's) lap being flown: 0 on the way to the lap's
                  first waypoint, 1, 2, ... after it, `laps` once all are flown; null for a
                  mission without a loop
    laps          the laps a looping mission flies (the bridge's patrol_laps; -1: until it is
                  stopped or a failsafe ends it), or null without a loop
    done          bool: every item flown
    error         why the mission failed ("upload failed: upload: item 3 (MAV_CMD_..., command
                  16, frame 6): vehicle answered MAV_MISSION_...", "vehicle refused: ...",
                  "vehicle restarted: ...", "start failed: timed out ...", "the vehicle
                  restarted: its boot clock went back ...; the mission was lost at item k",
                  "vehicle disarmed at item k before the mission finished"), or why it was
                  aborted ("hold requested: vehicle in GUIDED"), or, with "link_lost", what
                  the outage is ("link lost at item k: ..."); null otherwise. (A plan that
                  arrives, or whose start is interrupted, while the link is down waits in
                  "waiting_for_link" and is flown once the link is back. A mission in flight
                  whose link drops shows "link_lost" until the link is back: then "flying"
                  again, or "failed" with the cause, e.g. the vehicle restarted.)
    plan_file     the .plan file the mission was exported to, or null
    fence_items   number of fence items (vertices of the avoid clauses' exclusion polygons)
                  put on the vehicle for this mission (cleared when it ends)

Services (std_srvs/Trigger): `/drone/abort` holds (ArduPilot GUIDED, PX4 AUTO.LOITER) or
lands, per the `abort_action` parameter; `/drone/return_home` switches to RTL. Both end the
mission in flight as "aborted"; `success` and `message` say what the vehicle did.

Action (drone_ltl_interfaces/FlyInstruction): `/fly_instruction` flies one instruction in plain
English to its end (drone_bridge.fly_action: stages, feedback, what a cancel does).

Subscribed: `/plan/path` (nav_msgs/Path, frame "map"), `/plan/result` (String JSON, keys in
ltl_planner_node.interfaces; its `stamp` equals the header stamp of the matching path, which is
how a path gets its id), `/map/graph` (latched; the ENU origin and landmark cells).
"""
from __future__ import annotations

from typing import Any

from ltl_planner_node.interfaces import PATH_TOPIC  # noqa: F401 (the bridge's input topics)
from ltl_planner_node.interfaces import RESULT_KEYS, STAMP_KEYS
from ltl_planner_node.interfaces import RESULT_TOPIC as PLAN_RESULT_TOPIC  # noqa: F401
from osm_map_server.interfaces import (OPTIONAL_BOOL, OPTIONAL_FLOAT, OPTIONAL_INT,
                                       OPTIONAL_STR, check_keys)
from osm_map_server.safe_json import read_json, write_json

FIX_TOPIC = "/drone/fix"
POSE_TOPIC = "/drone/pose"
DRONE_STATUS_TOPIC = "/drone/status"
MISSION_STATUS_TOPIC = "/mission/status"
ABORT_SERVICE = "/drone/abort"
RETURN_HOME_SERVICE = "/drone/return_home"
FLY_INSTRUCTION_ACTION = "/fly_instruction"

DRONE_STATUS_KEYS = {"link": str, "address": str, "system_id": int,
                     "autopilot": OPTIONAL_STR, "mode": str, "armed": OPTIONAL_BOOL,
                     "lat": OPTIONAL_FLOAT, "lon": OPTIONAL_FLOAT, "alt": OPTIONAL_FLOAT,
                     "fix_type": int, "battery": OPTIONAL_INT, "on_ground": OPTIONAL_BOOL,
                     "age": OPTIONAL_FLOAT, "reconnects": int, "reboots": int,
                     "error": OPTIONAL_STR}
MISSION_STATUS_KEYS = {"id": OPTIONAL_STR, "state": str,
                       "current_item": OPTIONAL_INT, "items_reached": list, "total": int,
                       "waypoints": int, "landmarks_reached": list,
                       "lap": OPTIONAL_INT, "laps": OPTIONAL_INT, "done": bool,
                       "error": OPTIONAL_STR, "plan_file": OPTIONAL_STR,
                       "fence_items": int}
LINK_STATES = ("connecting", "connected", "lost")
ACTIVE_STATES = ("uploading", "starting", "flying", "link_lost")
FINAL_STATES = ("done", "failed", "replaced", "aborted")
MISSION_STATES = ("idle", "waiting_for_map", "waiting_for_link", *ACTIVE_STATES, *FINAL_STATES)


def status_json(payload: dict[str, Any], keys: dict[str, Any], what: str) -> str:
    """Serialise a status payload after checking it has exactly the documented keys."""
    check_keys(payload, keys, what)
    extra = set(payload) - set(keys)
    if extra:
        raise ValueError(f"{what}: undocumented keys {sorted(extra)}")
    return write_json(payload)


def drone_status_json(payload: dict[str, Any]) -> str:
    if payload.get("link") not in LINK_STATES:
        raise ValueError(f"/drone/status: unknown link state {payload.get('link')!r}")
    return status_json(payload, DRONE_STATUS_KEYS, "/drone/status")


def mission_status_json(payload: dict[str, Any]) -> str:
    if payload.get("state") not in MISSION_STATES:
        raise ValueError(f"/mission/status: unknown state {payload.get('state')!r}")
    return status_json(payload, MISSION_STATUS_KEYS, "/mission/status")


def drone_status_from_json(text: str) -> dict[str, Any]:
    """Read and check a /drone/status message (ValueError with a clear message)."""
    return check_keys(read_json(text, DRONE_STATUS_TOPIC), DRONE_STATUS_KEYS, DRONE_STATUS_TOPIC)


def mission_status_from_json(text: str) -> dict[str, Any]:
    """Read and check a /mission/status message (ValueError with a clear message)."""
    return check_keys(read_json(text, MISSION_STATUS_TOPIC), MISSION_STATUS_KEYS,
                      MISSION_STATUS_TOPIC)


def parse_plan_result(text: str) -> tuple[dict, tuple[int, int]]:
    """The /plan/result payload and its (sec, nanosec) stamp; ValueError on bad JSON/keys."""
    payload = check_keys(read_json(text, PLAN_RESULT_TOPIC), RESULT_KEYS, "/plan/result")
    stamp = check_keys(payload["stamp"], STAMP_KEYS, "/plan/result stamp")
    return payload, (stamp["sec"], stamp["nanosec"])
