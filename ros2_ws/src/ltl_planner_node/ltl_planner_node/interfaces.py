"""What the planner puts on (and takes off) the wire: topic names and the `/plan/result` JSON.

Subscribed: `/ltl/task` (std_msgs/String, postfix LTL), `/ltl/result` (the parser's JSON, for the
instruction id of a postfix), `/map/graph` (latched; topic, QoS and JSON in
osm_map_server.interfaces), `/drone/fix` (sensor_msgs/NavSatFix: the start cell), `/mission/status` (the bridge's JSON: a plan whose
mission ended is no longer being flown, so a newer plan does not supersede it).

Published: `/plan/path` (nav_msgs/Path, frame "map", ENU metres, one pose per cell centre of the
plan) and, just before it, `/plan/result` (std_msgs/String), one JSON object per task:

    id          the instruction id (from the parser's /ltl/result), or "task-<n>" for a task
                that came without one
    postfix     the task as received (str)
    infix       the formula in infix, or null when the postfix is malformed
    landmarks   [name, ...] landmark cells along the plan, in order, consecutive repeats collapsed
    cells       [cell, ...] the plan's cells, start first
    cost        metres along the plan, or null on an error
    start       the start cell, or null when there was no map to find it in
    stamp       {"sec": int, "nanosec": int}: the header stamp of the /plan/path published for
                this plan, so subscribers can match the two (error results: their own time)
    error       null, or why there is no plan (malformed formula, unknown landmark, unsatisfiable
                or unreachable task, no map within the timeout)
    superseded  false; true in the one extra result published for a plan that was being flown
                when a newer plan replaced it (its other keys repeat that plan's result)
"""
from __future__ import annotations

import json
from typing import Any

from osm_map_server.interfaces import check_keys

from . import ltl
from .planner import Plan

TASK_TOPIC = "/ltl/task"
PARSE_RESULT_TOPIC = "/ltl/result"
FIX_TOPIC = "/drone/fix"
MISSION_STATUS_TOPIC = "/mission/status"
PATH_TOPIC = "/plan/path"
RESULT_TOPIC = "/plan/result"

_OPTIONAL_STR = (str, type(None))
_OPTIONAL_INT = (int, type(None))
RESULT_KEYS: dict[str, type | tuple[type, ...]] = {
    "id": str, "postfix": str, "infix": _OPTIONAL_STR, "landmarks": list, "cells": list,
    "cost": (float, type(None)), "start": _OPTIONAL_INT, "stamp": dict, "error": _OPTIONAL_STR,
    "superseded": bool,
}
STAMP_KEYS: dict[str, type] = {"sec": int, "nanosec": int}
# The keys of the parser's /ltl/result that the planner reads (the parser documents them all).
PARSE_RESULT_KEYS: dict[str, type | tuple[type, ...]] = {"id": str, "postfix": _OPTIONAL_STR}
# The keys of the bridge's /mission/status that the planner reads, and the states that end one.
MISSION_STATUS_KEYS: dict[str, type | tuple[type, ...]] = {"id": _OPTIONAL_STR, "state": str}
MISSION_ENDED = ("done", "failed", "replaced")


def plan_result(task_id: str, postfix: str, plan: Plan, start: int,
                stamp: tuple[int, int]) -> dict[str, Any]:
    """The result of a plan; `stamp` is the header stamp of its /plan/path."""
    return {"id": task_id, "postfix": postfix, "infix": ltl.to_infix(plan.formula),
            "landmarks": list(plan.landmarks), "cells": list(plan.cells),
            "cost": float(plan.cost), "start": start, "stamp": _stamp(stamp), "error": None,
            "superseded": False}


def error_result(task_id: str, postfix: str, message: str, stamp: tuple[int, int], *,
                 infix: str | None = None, start: int | None = None) -> dict[str, Any]:
    """The result of a task that has no plan, saying why."""
    return {"id": task_id, "postfix": postfix, "infix": infix, "landmarks": [], "cells": [],
            "cost": None, "start": start, "stamp": _stamp(stamp), "error": message,
            "superseded": False}


def superseded(result: dict[str, Any]) -> dict[str, Any]:
    """The notice that a published plan was replaced: the same result, marked superseded."""
    return {**result, "superseded": True}


def result_to_json(result: dict[str, Any]) -> str:
    """Serialise a result after checking it, so that no malformed result is ever published."""
    return json.dumps(check_result(result), ensure_ascii=False)


def result_from_json(text: str | bytes) -> dict[str, Any]:
    """Read and check a /plan/result message; ValueError with a clear message on bad input."""
    try:
        payload = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"/plan/result is not JSON: {err}") from None
    return check_result(payload)


def check_result(payload: Any) -> dict[str, Any]:
    """Check keys and types, the stamp, and that a result is either a plan or an error."""
    check_keys(payload, RESULT_KEYS, "/plan/result")
    check_keys(payload["stamp"], STAMP_KEYS, "/plan/result stamp")
    if not all(isinstance(c, int) and not isinstance(c, bool) for c in payload["cells"]):
        raise ValueError("/plan/result cells must be a list of cell ids")
    if not all(isinstance(n, str) for n in payload["landmarks"]):
        raise ValueError("/plan/result landmarks must be a list of names")
    if (payload["error"] is None) == (payload["cost"] is None):
        raise ValueError("/plan/result has exactly one of cost (a plan) and error")
    if payload["error"] is None and not payload["cells"]:
        raise ValueError("/plan/result: a plan has at least its start cell")
    return payload


def parsed_task(text: str | bytes) -> tuple[str, str | None]:
    """(instruction id, postfix or None for a parse error) of a /ltl/result message."""
    try:
        payload = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"/ltl/result is not JSON: {err}") from None
    check_keys(payload, PARSE_RESULT_KEYS, "/ltl/result")
    return payload["id"], payload["postfix"]


def ended_mission(text: str | bytes) -> str | None:
    """The plan id of a /mission/status that reports its mission ended, else None."""
    try:
        payload = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"/mission/status is not JSON: {err}") from None
    check_keys(payload, MISSION_STATUS_KEYS, "/mission/status")
    return payload["id"] if payload["state"] in MISSION_ENDED else None


def _stamp(stamp: tuple[int, int]) -> dict[str, int]:
    sec, nanosec = stamp
    return {"sec": int(sec), "nanosec": int(nanosec)}
