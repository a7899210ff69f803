"""What the planner puts on (and takes off) the wire: topic names and the `/plan/result` JSON.

Subscribed: `/ltl/task` (std_msgs/String, postfix LTL), `/ltl/result` (the parser's JSON, for the
instruction id of a postfix), `/map/graph` (latched; topic, QoS and JSON in
osm_map_server.interfaces), `/drone/fix` (sensor_msgs/NavSatFix: the start cell),
`/mission/status` (the bridge's JSON: a plan whose mission ended is no longer being flown, so a
newer plan does not supersede it).

Published: `/plan/path` (nav_msgs/Path, frame "map", ENU metres, one pose per cell centre of the
plan; for a lasso the prefix `cells`, then the lap `cycle[1:]`, then `cycle[0]` again: the poses
from index len(cells) - 1 on are one lap, from its first cell back to it) and, just before it,
`/plan/result` (std_msgs/String), one JSON object per task:

    id          the instruction id (from the parser's /ltl/result), or "task-<n>" for a task
                that came without one
    postfix     the task as received (str)
    infix       the formula in infix, or null when the postfix is malformed
    landmarks   [name, ...] landmark cells along `cells`, in order, consecutive repeats collapsed
    cells       [cell, ...] the plan's cells, start first (a lasso's: up to its cycle's first cell)
    cost        metres along `cells`, or null on an error
    semantics   "finite" (LTLf: a path, flown once) or "infinite" (a recurrence: a lasso whose
                cycle is flown again and again), or null when the postfix is malformed
    cycle       [cell, ...] one lap of a lasso, starting at cells[-1] (its last cell leads back
                to it); [] for a path, and for a lasso met by staying at cells[-1]
    cycle_landmarks  [name, ...] landmark cells along the lap, in order
    cycle_cost  metres of one lap (back to its first cell), or null without a cycle
    optimal     false when the planning deadline cut the search after a lasso was found (the
                answer is the best one found); true otherwise
    start       the start cell, or null when there was no map to find it in
    stamp       {"sec": int, "nanosec": int}: the header stamp of the /plan/path published for
                this plan, so subscribers can match the two (error results: their own time)
    error       null, or why there is no plan (malformed formula, unknown landmark, unsatisfiable
                or unreachable task, no map within the timeout)
    superseded  false; true in the one extra result published for a plan that was being flown
                when a newer plan replaced it (its other keys repeat that plan's result)
"""
from __future__ import annotations

from typing import Any

from osm_map_server.interfaces import OPTIONAL_FLOAT, OPTIONAL_INT, OPTIONAL_STR, check_keys
from osm_map_server.safe_json import read_json, write_json

from . import ltl
from .planner import Plan

TASK_TOPIC = "/ltl/task"
PARSE_RESULT_TOPIC = "/ltl/result"
FIX_TOPIC = "/drone/fix"
MISSION_STATUS_TOPIC = "/mission/status"
PATH_TOPIC = "/plan/path"
RESULT_TOPIC = "/plan/result"

RESULT_KEYS: dict[str, type | tuple[type, ...]] = {
    "id": str, "postfix": str, "infix": OPTIONAL_STR, "landmarks": list, "cells": list,
    "cost": OPTIONAL_FLOAT, "start": OPTIONAL_INT, "stamp": dict, "error": OPTIONAL_STR,
    "superseded": bool, "semantics": OPTIONAL_STR, "cycle": list, "cycle_landmarks": list,
    "cycle_cost": OPTIONAL_FLOAT, "optimal": bool,
}
SEMANTICS = (ltl.FINITE, ltl.INFINITE)
STAMP_KEYS: dict[str, type] = {"sec": int, "nanosec": int}
# The keys of the parser's /ltl/result that the planner reads (the parser documents them all).
PARSE_RESULT_KEYS: dict[str, type | tuple[type, ...]] = {"id": str, "postfix": OPTIONAL_STR}
# The keys of the bridge's /mission/status that the planner reads, and the states that end one.
MISSION_STATUS_KEYS: dict[str, type | tuple[type, ...]] = {"id": OPTIONAL_STR, "state": str}
MISSION_ENDED = ("done", "failed", "replaced", "aborted")


def plan_result(task_id: str, postfix: str, plan: Plan, start: int,
                stamp: tuple[int, int]) -> dict[str, Any]:
    """The result of a plan; `stamp` is the header stamp of its /plan/path."""
    return {"id": task_id, "postfix": postfix, "infix": ltl.to_infix(plan.formula),
            "landmarks": list(plan.landmarks), "cells": list(plan.cells),
            "cost": float(plan.cost), "start": start, "stamp": _stamp(stamp), "error": None,
            "superseded": False, "semantics": plan.semantics, "cycle": list(plan.cycle),
            "cycle_landmarks": list(plan.cycle_landmarks),
            "cycle_cost": float(plan.cycle_cost) if plan.cycle else None,
            "optimal": plan.optimal}


def error_result(task_id: str, postfix: str, message: str, stamp: tuple[int, int], *,
                 infix: str | None = None, start: int | None = None,
                 semantics: str | None = None) -> dict[str, Any]:
    """The result of a task that has no plan, saying why."""
    return {"id": task_id, "postfix": postfix, "infix": infix, "landmarks": [], "cells": [],
            "cost": None, "start": start, "stamp": _stamp(stamp), "error": message,
            "superseded": False, "semantics": semantics, "cycle": [], "cycle_landmarks": [],
            "cycle_cost": None, "optimal": True}


def path_cells(result: dict[str, Any]) -> list[int]:
    """The cells of a result's /plan/path: the prefix, then one lap back to its first cell."""
    cycle = result["cycle"]
    return list(result["cells"]) + (cycle[1:] + cycle[:1] if cycle else [])


def superseded(result: dict[str, Any]) -> dict[str, Any]:
    """The notice that a published plan was replaced: the same result, marked superseded."""
    return {**result, "superseded": True}


def result_to_json(result: dict[str, Any]) -> str:
    """Serialise a result after checking it, so that no malformed result is ever published."""
    return write_json(check_result(result))


def result_from_json(text: str | bytes) -> dict[str, Any]:
    """Read and check a /plan/result message; ValueError with a clear message on bad input."""
    return check_result(read_json(text, RESULT_TOPIC))


def check_result(payload: Any) -> dict[str, Any]:
    """Check keys and types, the stamp, and that a result is either a plan or an error."""
    check_keys(payload, RESULT_KEYS, "/plan/result")
    check_keys(payload["stamp"], STAMP_KEYS, "/plan/result stamp")
    for key in ("cells", "cycle"):
        if not all(isinstance(c, int) and not isinstance(c, bool) for c in payload[key]):
            raise ValueError(f"/plan/result {key} must be a list of cell ids")
    if payload["semantics"] not in (*SEMANTICS, None):
        raise ValueError(f"/plan/result semantics must be one of {SEMANTICS} or null")
    if payload["cycle"] and payload["cycle"][0] != (payload["cells"] or [None])[-1]:
        raise ValueError("/plan/result cycle must start at the last of cells")
    if bool(payload["cycle"]) != (payload["cycle_cost"] is not None):
        raise ValueError("/plan/result has a cycle_cost exactly when it has a cycle")
    if not all(isinstance(n, str) for key in ("landmarks", "cycle_landmarks")
               for n in payload[key]):
        raise ValueError("/plan/result landmarks and cycle_landmarks must be lists of names")
    if (payload["error"] is None) == (payload["cost"] is None):
        raise ValueError("/plan/result has exactly one of cost (a plan) and error")
    if payload["error"] is None and not payload["cells"]:
        raise ValueError("/plan/result: a plan has at least its start cell")
    return payload


def parsed_task(text: str | bytes) -> tuple[str, str | None]:
    """(instruction id, postfix or None for a parse error or a dry run, which asks for the
    reading only and sends no task) of a /ltl/result message."""
    payload = check_keys(read_json(text, PARSE_RESULT_TOPIC), PARSE_RESULT_KEYS, "/ltl/result")
    return payload["id"], None if payload.get("dry_run") is True else payload["postfix"]


def ended_mission(text: str | bytes) -> str | None:
    """The plan id of a /mission/status that reports its mission ended, else None."""
    payload = check_keys(read_json(text, MISSION_STATUS_TOPIC), MISSION_STATUS_KEYS,
                         "/mission/status")
    return payload["id"] if payload["state"] in MISSION_ENDED else None


def _stamp(stamp: tuple[int, int]) -> dict[str, int]:
    sec, nanosec = stamp
    return {"sec": int(sec), "nanosec": int(nanosec)}
