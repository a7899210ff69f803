"""The FlyInstruction action (drone_ltl_interfaces), served by the bridge: one instruction in
plain English, flown to its end through the running graph.

A goal's text goes out on /instruction under an id of its own, "fly-" and the first 16 hex
digits of the goal id (so /ltl/result, /plan/result and /mission/status can be told apart by
anyone); the server follows the parser's and the planner's answers for that id, then the
bridge's mission of that id.
Feedback: "parsing", "planning", then "flying" with the mission status on every change. The goal
succeeds when the mission is done and aborts when the parse, the plan or the mission fails (or a
newer plan replaces it); the result's `error` says why. A cancel in flight does what
/drone/abort does (hold or land, per `abort_action`); a cancel before the flight keeps the plan
from being flown. The JSON answers become the typed messages field by field (`to_message`).
"""
from __future__ import annotations

import collections
import importlib
import json
import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from std_msgs.msg import String

from drone_bridge.interfaces import FINAL_STATES, FLY_INSTRUCTION_ACTION
from drone_ltl_interfaces.action import FlyInstruction
from drone_ltl_interfaces.msg import LtlResult, MissionStatus, PlanResult
from ltl_parser_node.interfaces import INSTRUCTION_TOPIC
from ltl_parser_node.interfaces import RESULT_TOPIC as PARSE_RESULT_TOPIC
from ltl_parser_node.interfaces import result_from_json
from osm_map_server.ros_node import BURST_DEPTH, guarded, wait_for_subscribers

MAX_GOALS = 4  # goals followed at once; each holds an executor thread (see bridge main())
POLL_S = 0.1  # how often a waiting goal looks for a cancel
ENDED_WAIT_S = 3.0  # after an abort, for the mission's final status (the result carries it)
CANCELED_MEMORY = 100  # ids of canceled goals whose plan must not be flown, newest kept
_FLOATS = ("float", "double")  # the names get_fields_and_field_types() gives
_INTS = ("int8", "int16", "int32", "int64")


def to_message(cls: type, payload: Mapping[str, Any]) -> Any:
    """The typed message `cls` from a JSON payload with its field names (extra keys ignored).
    A null float becomes NaN and a null integer -1, as the .msg files say; nested messages and
    sequences of them are filled the same way."""
    message = cls()
    for name, kind in cls.get_fields_and_field_types().items():
        value = payload.get(name)
        if value is None:
            if kind in _FLOATS:
                setattr(message, name, math.nan)
            elif kind in _INTS:
                setattr(message, name, -1)
            continue
        setattr(message, name, _field_value(kind, value))
    return message


def _field_value(kind: str, value: Any) -> Any:
    if kind.startswith("sequence<"):
        return [_field_value(kind[len("sequence<"):-1], v) for v in value]
    if "/" in kind:  # a nested message: "package/Name"
        package, name = kind.split("/")
        return to_message(getattr(importlib.import_module(f"{package}.msg"), name), value)
    return float(value) if kind in _FLOATS else value


def instruction_id_of(goal_id: Any) -> str:
    """The instruction id a goal's answers and mission carry (goal_id: unique_identifier_msgs
    UUID)."""
    return f"fly-{bytes(goal_id.uuid).hex()[:16]}"


class GoalEnded(Exception):
    """How a goal ends early: "abort" (the error says why) or "canceled"."""

    def __init__(self, how: str, error: str):
        super().__init__(error)
        self.how = how


@dataclass
class Followed:
    """What arrived so far for one goal's instruction id."""

    parse: dict | None = None
    plan: dict | None = None
    mission: dict | None = None  # the latest /mission/status of this id
    taken_up: bool = False  # the bridge has handed its plan to the MAVLink side


class FlyInstructionServer:
    """The action server on the bridge node. `on_plan_result` and `on_mission_status` are fed
    by the bridge (which reads /plan/result and makes /mission/status anyway); the bridge asks
    `take_up(id)` before it flies a plan, which says no to the plan of a canceled goal.
    `abort(action)` is the bridge's abort (its runner's request), `parameter(name)` reads its
    parameters."""

    def __init__(self, node: Node, abort: Callable[[str], tuple[bool, str]],
                 parameter: Callable[[str], Any]):
        self.node = node
        self._abort = abort
        self._parameter = parameter
        self._changed = threading.Condition()
        self._followed: dict[str, Followed] = {}
        self._canceled: collections.OrderedDict[str, None] = collections.OrderedDict()
        group = ReentrantCallbackGroup()
        self._instruction_pub = node.create_publisher(String, INSTRUCTION_TOPIC, 10)
        node.create_subscription(String, PARSE_RESULT_TOPIC,
                                 guarded(node, PARSE_RESULT_TOPIC, self._on_parse),
                                 BURST_DEPTH, callback_group=group)  # others' bursts too
        self._server = ActionServer(node, FlyInstruction, FLY_INSTRUCTION_ACTION, self._execute,
                                    goal_callback=self._on_goal,
                                    cancel_callback=lambda handle: CancelResponse.ACCEPT,
                                    callback_group=group)

    # ---- fed by the bridge ----
    def on_plan_result(self, payload: dict) -> None:
        if not payload["superseded"]:
            self._update(payload["id"], lambda f: setattr(f, "plan", payload))

    def on_mission_status(self, status: dict) -> None:
        if status["id"] is not None:
            self._update(status["id"], lambda f: setattr(f, "mission", status))

    def take_up(self, instruction_id: str) -> bool:
        """May the bridge fly this plan? Not if its goal was canceled."""
        with self._changed:
            if instruction_id in self._canceled:
                return False
            if instruction_id in self._followed:
                self._followed[instruction_id].taken_up = True
            return True

    def destroy(self) -> None:
        self._server.destroy()

    # ---- ROS callbacks ----
    def _on_parse(self, msg: String) -> None:
        try:
            payload = result_from_json(msg.data)
        except ValueError as exc:
            self.node.get_logger().error(f"FlyInstruction: ignoring {PARSE_RESULT_TOPIC}: {exc}")
            return
        self._update(payload["id"], lambda f: setattr(f, "parse", payload))

    def _on_goal(self, goal: FlyInstruction.Goal) -> GoalResponse:
        with self._changed:
            busy = len(self._followed) >= MAX_GOALS
        if busy:
            self.node.get_logger().warning(f"FlyInstruction: refusing a goal, {MAX_GOALS} are "
                                           "already being followed")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute(self, handle: ServerGoalHandle) -> FlyInstruction.Result:
        instruction_id = instruction_id_of(handle.goal_id)
        with self._changed:
            self._followed[instruction_id] = followed = Followed()
        result = FlyInstruction.Result()
        try:
            self._follow(handle, instruction_id, followed, result)
            handle.succeed()
        except GoalEnded as ended:
            result.error = str(ended)
            if followed.mission:
                result.mission = to_message(MissionStatus, followed.mission)
            if ended.how == "canceled":
                handle.canceled()
            else:
                handle.abort()
        finally:
            with self._changed:
                del self._followed[instruction_id]
        self.node.get_logger().info(f"FlyInstruction {instruction_id}: "
                                    f"{result.error or 'mission done'}")
        return result

    # ---- following one goal ----
    def _follow(self, handle: ServerGoalHandle, instruction_id: str, followed: Followed,
                result: FlyInstruction.Result) -> None:
        timeout = self._parameter("instruction_timeout")
        handle.publish_feedback(FlyInstruction.Feedback(stage="parsing"))
        if not wait_for_subscribers(self._instruction_pub, time.monotonic() + timeout):
            raise GoalEnded("abort", f"no parser subscribed to {INSTRUCTION_TOPIC} within "
                            f"{timeout:g} s")
        self._instruction_pub.publish(String(data=json.dumps(
            {"id": instruction_id, "text": handle.request.text})))
        parse = self._wait(handle, instruction_id, lambda: followed.parse, timeout,
                           "the parser's answer")
        result.parse = to_message(LtlResult, parse)
        if parse["error"]:
            raise GoalEnded("abort", f"parse: {parse['error']}")
        handle.publish_feedback(FlyInstruction.Feedback(stage="planning"))
        plan = self._wait(handle, instruction_id, lambda: followed.plan, timeout,
                          "the planner's answer")
        result.plan = to_message(PlanResult, plan)
        if plan["error"]:
            raise GoalEnded("abort", f"plan: {plan['error']}")
        self._fly(handle, instruction_id, followed, result, timeout)

    def _fly(self, handle: ServerGoalHandle, instruction_id: str, followed: Followed,
             result: FlyInstruction.Result, timeout: float) -> None:
        """Feedback on every change of this id's mission status until the mission ends (no
        deadline once the bridge has taken the plan up: a patrol may fly until canceled)."""
        status = self._wait(handle, instruction_id, lambda: followed.mission, timeout,
                            "the bridge to take the plan up")
        while True:
            result.mission = to_message(MissionStatus, status)
            handle.publish_feedback(FlyInstruction.Feedback(stage="flying",
                                                            mission=result.mission))
            if status["state"] in FINAL_STATES:
                break
            status = self._wait(handle, instruction_id,
                                lambda last=status: followed.mission != last and followed.mission,
                                None, "the mission")
        if status["state"] != "done":
            why = ("replaced by a newer plan" if status["state"] == "replaced"
                   else status["error"])
            raise GoalEnded("abort", f"mission {status['state']}: {why}")

    def _wait(self, handle: ServerGoalHandle, instruction_id: str, value: Callable[[], Any],
              timeout: float | None, what: str) -> Any:
        """value() once it is set; a cancel or the deadline ends the goal (GoalEnded)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._changed:
            while not (found := value()):
                if handle.is_cancel_requested:
                    break
                if deadline is not None and time.monotonic() > deadline:
                    raise GoalEnded("abort", f"no answer within {timeout:g} s waiting for "
                                    f"{what}")
                self._changed.wait(POLL_S)
        if found:
            return found
        raise self._cancel(instruction_id)

    def _cancel(self, instruction_id: str) -> GoalEnded:
        """Keep the goal's plan from being flown; if the bridge has taken it up, abort it."""
        with self._changed:
            self._canceled[instruction_id] = None
            while len(self._canceled) > CANCELED_MEMORY:
                self._canceled.popitem(last=False)
            followed = self._followed[instruction_id]
            flying = followed.taken_up and not (followed.mission and
                                                followed.mission["state"] in FINAL_STATES)
        if not flying:
            return GoalEnded("canceled", "canceled before the flight")
        ok, message = self._abort(self._parameter("abort_action"))
        with self._changed:  # the bridge publishes the aborted mission within a tick
            self._changed.wait_for(lambda: followed.mission and
                                   followed.mission["state"] in FINAL_STATES, ENDED_WAIT_S)
        return GoalEnded("canceled", f"canceled: {message}" if ok
                         else f"canceled, but the abort failed: {message}")

    def _update(self, instruction_id: str, change: Callable[[Followed], None]) -> None:
        with self._changed:
            followed = self._followed.get(instruction_id)
            if followed is not None:
                change(followed)
                self._changed.notify_all()
