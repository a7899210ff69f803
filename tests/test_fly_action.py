"""The bridge's FlyInstruction action (drone_ltl_interfaces) on the whole graph that bringup.py
starts: real processes, real DDS, real UDP MAVLink. A goal is parsed, planned and flown with
feedback at each stage; a newer goal replaces a flying one (aborted, saying so); a text the
parser cannot read aborts with its error; a cancel before the flight keeps the plan from being
flown, a cancel in flight holds the vehicle."""
from __future__ import annotations

import json
from typing import Any

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from std_msgs.msg import String

import bringup
from drone_bridge.fly_action import instruction_id_of
from drone_bridge.interfaces import FLY_INSTRUCTION_ACTION
from drone_ltl_interfaces.action import FlyInstruction
from drone_ltl_interfaces.msg import MissionStatus
from ltl_planner_node.planner import plan
from osm_map_server.environment import Environment
from ros_graph import spin_until
from test_bridge_node import TIMEOUT, Graph, env, route_to, start  # noqa: F401 (env: fixture)
from test_bringup import current_cell, graph, helsinki  # noqa: F401 (the fixtures)

FLIGHT_TIMEOUT = 180  # deadlines on a loaded machine, never asserted as durations


class Goal:
    """One goal sent through the supervisor's node, its feedback collected."""

    def __init__(self, sup: bringup.Supervisor, client: ActionClient, text: str):
        self.sup = sup
        self.feedback: list[FlyInstruction.Feedback] = []
        sent = client.send_goal_async(FlyInstruction.Goal(text=text),
                                      feedback_callback=lambda f: self.feedback.append(
                                          f.feedback))
        sup.spin_until(sent.done, 30, f"the goal {text!r} to be answered")
        self.handle = sent.result()
        assert self.handle.accepted
        self._result = self.handle.get_result_async()

    def stages(self) -> list[str]:
        return [f.stage for f in self.feedback]

    def wait_flying(self) -> None:
        self.sup.spin_until(lambda: any(f.mission.state == MissionStatus.STATE_FLYING
                                        for f in self.feedback), FLIGHT_TIMEOUT, "flying feedback")

    def result(self) -> tuple[int, FlyInstruction.Result]:
        self.sup.spin_until(self._result.done, FLIGHT_TIMEOUT, "the goal's result")
        answer = self._result.result()
        return answer.status, answer.result


def client_for(sup: bringup.Supervisor) -> ActionClient:
    client = ActionClient(sup.node, FlyInstruction, FLY_INSTRUCTION_ACTION)
    sup.spin_until(client.server_is_ready, 60, "the bridge's FlyInstruction server")
    return client


def far_and_near(env: Environment, start: int) -> tuple[Any, Any]:
    cost = {lm.name: plan(env.graph, f"{lm.proposition} F", start).cost
            for lm in env.landmarks if lm.cell != start}
    far = max((lm for lm in env.landmarks if lm.name in cost), key=lambda lm: cost[lm.name])
    near = min((lm for lm in env.landmarks if lm.name in cost and lm.cell != far.cell),
               key=lambda lm: cost[lm.name])
    return far, near


def test_a_cancel_before_the_flight_keeps_the_plan_from_being_flown(spawn, ros_node,
                                                                     env) -> None:
    """The bridge and drone-sitl alone (first in this file: before the bringup graph, which
    has a bridge of its own, starts); the test plays parser and planner. It sees the goal's
    instruction on /instruction and cancels while no answer has come; then it plans that
    instruction anyway, and the bridge does not fly a canceled goal's plan."""
    start(spawn, env, "--speedup", "10")
    graph = Graph(ros_node, env)
    graph.wait_link("connected")
    instructions: list[dict] = []
    ros_node.create_subscription(String, "/instruction",
                                 lambda m: instructions.append(json.loads(m.data)), 10)
    client = ActionClient(ros_node, FlyInstruction, FLY_INSTRUCTION_ACTION)
    spin_until(ros_node, client.server_is_ready, TIMEOUT, "the bridge's FlyInstruction server")
    sent = client.send_goal_async(FlyInstruction.Goal(text="Fly to the far end"))
    spin_until(ros_node, sent.done, TIMEOUT, "the goal to be answered")
    handle = sent.result()
    instruction_id = instruction_id_of(handle.goal_id)
    spin_until(ros_node, lambda: {"id": instruction_id, "text": "Fly to the far end"}
               in instructions, TIMEOUT, "the goal's instruction on /instruction")
    canceling = handle.cancel_goal_async()
    spin_until(ros_node, canceling.done, TIMEOUT, "the cancel to be answered")
    result = handle.get_result_async()
    spin_until(ros_node, result.done, TIMEOUT, "the canceled goal's result")
    assert result.result().status == GoalStatus.STATUS_CANCELED
    assert result.result().result.error == "canceled before the flight"
    far = max(env.landmarks, key=lambda lm: len(route_to(env, lm)))
    graph.send_plan(instruction_id, route_to(env, far), sec=500)
    mission = graph.wait_state(instruction_id, "aborted", "uploading", "starting", "flying")
    assert mission["state"] == "aborted" and mission["items_reached"] == [], mission
    assert "canceled before the flight" in mission["error"]
    assert not any(status["armed"] for status in graph.drone), "the vehicle was armed"


def test_a_newer_goal_replaces_a_flying_one_and_is_flown_to_the_end(graph, helsinki) -> None:
    _, sup = graph
    client = client_for(sup)
    far, near = far_and_near(helsinki, current_cell(sup, helsinki))
    first = Goal(sup, client, f"Fly to {far.name}")
    first.wait_flying()
    second = Goal(sup, client, f"Go to {near.name}")
    status, result = first.result()
    assert status == GoalStatus.STATUS_ABORTED, result
    assert result.error == "mission replaced: replaced by a newer plan", result.error
    assert result.mission.state == MissionStatus.STATE_REPLACED
    status, result = second.result()
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error
    assert result.error == "" and result.parse.error == "" and result.plan.error == ""
    assert near.proposition in result.parse.postfix and list(result.plan.cells)
    assert result.mission.state == MissionStatus.STATE_DONE and result.mission.done
    assert result.mission.id == result.parse.id == result.plan.id
    assert list(result.mission.landmarks_reached)[-1] == near.name
    stages = second.stages()
    assert stages[:2] == ["parsing", "planning"] and set(stages[2:]) == {"flying"}, stages
    reached = [list(f.mission.items_reached) for f in second.feedback[2:]]
    assert all(a == b[:len(a)] for a, b in zip(reached, reached[1:])), reached  # only grows
    assert second.feedback[-1].mission == result.mission
    sup.spin_until(sup.landed, FLIGHT_TIMEOUT, "the vehicle to land and disarm")


def test_a_goal_the_parser_cannot_read_aborts_with_its_error(graph) -> None:
    _, sup = graph
    goal = Goal(sup, client_for(sup), "Fly to the moon base and back")
    status, result = goal.result()
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error.startswith("parse: ") and result.parse.error in result.error
    assert result.parse.postfix == "" and result.mission.state == ""
    assert goal.stages() == ["parsing"]


def test_a_cancel_in_flight_holds_the_vehicle_and_ends_the_goal_canceled(graph,
                                                                         helsinki) -> None:
    _, sup = graph
    far, _ = far_and_near(helsinki, current_cell(sup, helsinki))
    goal = Goal(sup, client_for(sup), f"Fly to {far.name}")
    goal.wait_flying()
    canceling = goal.handle.cancel_goal_async()
    sup.spin_until(canceling.done, 30, "the cancel to be answered")
    assert len(canceling.result().goals_canceling) == 1
    status, result = goal.result()
    assert status == GoalStatus.STATUS_CANCELED, result.error
    assert result.error == "canceled: hold: vehicle in GUIDED", result.error
    assert result.mission.state == MissionStatus.STATE_ABORTED
    assert "hold requested" in result.mission.error
    sup.spin_until(lambda: sup.vehicle_status.get("mode") == "GUIDED", 30, "GUIDED")
    assert sup.vehicle_status["armed"] and not sup.vehicle_status["on_ground"]
