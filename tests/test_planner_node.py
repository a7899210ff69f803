"""The planner node as a real process over DDS: a task waits for the map (then errors), learns its
instruction id from the parser's result, gets a path whose stamp matches its result, replaces the
plan being flown (superseded) unless its mission ended, plans from the drone's fix, and survives
malformed tasks."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from drone_bridge.interfaces import ACTIVE_STATES, FINAL_STATES, mission_status_json
from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import NavSatFix
from std_msgs.msg import String

from ltl_planner_node import ltl
from ltl_planner_node.interfaces import ended_mission, result_from_json
from ltl_planner_node.planner import plan
from osm_map_server.environment import load_environment
from osm_map_server.interfaces import environment_to_json
from osm_map_server.ros_node import BURST_DEPTH
from ros_graph import LATCHED, spin_until

PLANNER = str(Path(sys.executable).parent / "planner")
DISCOVERY_S = 20.0
ANSWER_S = 15.0


@pytest.fixture(scope="module")
def helsinki():
    return load_environment("helsinki")


class Wire:
    """The test node's ends of the planner's topics."""

    def __init__(self, node):
        self.node = node
        self.results: list[dict] = []
        self.paths: list[PathMsg] = []
        self.task = node.create_publisher(String, "/ltl/task", BURST_DEPTH)
        self.parse = node.create_publisher(String, "/ltl/result", BURST_DEPTH)
        self.fix = node.create_publisher(NavSatFix, "/drone/fix", 10)
        self.graph = node.create_publisher(String, "/map/graph", LATCHED)
        self.mission = node.create_publisher(String, "/mission/status", BURST_DEPTH)
        node.create_subscription(String, "/plan/result",
                                 lambda m: self.results.append(result_from_json(m.data)),
                                 BURST_DEPTH)
        node.create_subscription(PathMsg, "/plan/path", self.paths.append, 10)

    def send(self, postfix: str, instruction_id: str | None = None) -> None:
        """What the parser does: its result first (when there is an id), then the task."""
        if instruction_id is not None:
            self.parse.publish(String(data=json.dumps({
                "id": instruction_id, "instruction": "test", "postfix": postfix,
                "infix": None, "score": 0.0, "nbest": [], "landmarks": [], "readback": None,
                "error": None})))
        self.task.publish(String(data=postfix))

    def result(self, instruction_id: str, superseded: bool = False) -> dict:
        found = lambda: [r for r in self.results  # noqa: E731
                         if r["id"] == instruction_id and r["superseded"] == superseded]
        spin_until(self.node, lambda: bool(found()), ANSWER_S, f"/plan/result {instruction_id}")
        return found()[0]

    def path_for(self, result: dict) -> PathMsg:
        stamp = (result["stamp"]["sec"], result["stamp"]["nanosec"])
        match = lambda: [p for p in self.paths  # noqa: E731
                         if (p.header.stamp.sec, p.header.stamp.nanosec) == stamp]
        spin_until(self.node, lambda: bool(match()), ANSWER_S, "the /plan/path of a result")
        return match()[0]


def test_planner_node_end_to_end(spawn, ros_node, helsinki):
    wire = Wire(ros_node)
    planner = spawn(PLANNER, "--ros-args", "-p", "map_timeout:=2.0", "-p", "id_wait:=0.3",
                    name="planner")
    for topic in ("/ltl/task", "/ltl/result", "/map/graph", "/drone/fix", "/mission/status"):
        spin_until(ros_node, lambda t=topic: ros_node.count_subscribers(t) > 0, DISCOVERY_S,
                   f"the planner subscribed to {topic}")
    spin_until(ros_node, lambda: ros_node.count_publishers("/plan/result") > 0, DISCOVERY_S,
               "the planner's /plan/result")

    # A task before any map waits for it, then errors; it gets its own id (no parser result).
    wire.send("at_porthania F")
    early = wire.result("task-1")
    assert early["error"] == "no map on /map/graph within map_timeout=2 s"
    assert early["cells"] == [] and early["cost"] is None

    # With the map: the parser's id, the cheapest plan, and a path stamped like its result.
    wire.graph.publish(String(data=environment_to_json(helsinki)))
    task = "at_ateneum at_porthania F & F at_kaisa_talo ! G &"
    wire.send(task, "instr-7")
    first = wire.result("instr-7")
    expected = plan(helsinki.graph, task, helsinki.home_cell)
    assert first["error"] is None and first["start"] == helsinki.home_cell
    assert first["cells"] == expected.cells and first["landmarks"] == expected.landmarks
    assert first["cost"] == pytest.approx(expected.cost)
    assert first["infix"] == ltl.to_infix(ltl.parse_postfix(task))
    path = wire.path_for(first)
    assert path.header.frame_id == "map" and len(path.poses) == len(first["cells"])
    for pose, cell in zip(path.poses, first["cells"]):
        east, north = helsinki.graph.nodes[cell]["enu"]
        assert (pose.pose.position.x, pose.pose.position.y) == pytest.approx((east, north))

    # Errors leave the node running and the plan being flown in place.
    wire.send("at_porthania &", "instr-8")
    assert "malformed formula" in wire.result("instr-8")["error"]
    wire.send("at_nowhere F")
    assert "unknown proposition(s) at_nowhere" in wire.result("task-2")["error"]
    wire.send("at_porthania F at_porthania ! G &", "instr-9")
    assert "unsatisfiable" in wire.result("instr-9")["error"]
    assert not any(r["superseded"] for r in wire.results)

    # A new plan replaces the one being flown, which is reported superseded, stamp and all; the
    # start is the cell of the drone's fix.
    station = helsinki.landmark("Helsinki Central Railway Station")
    wire.fix.publish(NavSatFix(latitude=station.lat, longitude=station.lon))
    for attempt in range(5):  # the fix and the task travel on different topics
        wire.send("at_porthania F", f"instr-10.{attempt}")
        latest = wire.result(f"instr-10.{attempt}")
        if latest["start"] == station.cell:
            break
        wire.fix.publish(NavSatFix(latitude=station.lat, longitude=station.lon))
    assert latest["start"] == station.cell and latest["landmarks"][0] == station.name
    replaced = wire.result("instr-7", superseded=True)
    assert {k: v for k, v in replaced.items() if k != "superseded"} == \
        {k: v for k, v in first.items() if k != "superseded"}
    assert latest["landmarks"][-1] == "Porthania"

    # Once the bridge reports that mission done, the next plan supersedes nothing.
    ended = latest["id"]
    for attempt in range(5):  # the status and the task travel on different topics
        wire.mission.publish(String(data=mission_status_json(
            {"id": ended, "state": "done", "current_item": 4, "items_reached": [1, 2, 3, 4],
             "total": 5, "waypoints": 2, "landmarks_reached": [], "lap": None, "laps": None,
             "done": True, "error": None, "plan_file": None, "fence_items": 0})))
        wire.send("at_ateneum F", f"instr-11.{attempt}")
        wire.result(f"instr-11.{attempt}")  # comes after any superseded notice it caused
        if not any(r["superseded"] and r["id"] == ended for r in wire.results):
            break
        ended = f"instr-11.{attempt}"
    assert not any(r["superseded"] and r["id"] == ended for r in wire.results)
    assert planner.popen.poll() is None, planner.output()


def test_every_final_state_of_the_bridge_ends_the_plan_being_flown() -> None:
    """The planner's reading of /mission/status against the bridge's own state lists (the
    planner cannot import the bridge: it is the bridge's dependency)."""
    for state in FINAL_STATES + ACTIVE_STATES:
        status = json.dumps({"id": "instr-1", "state": state})
        assert ended_mission(status) == ("instr-1" if state in FINAL_STATES else None), state


def test_planner_node_plans_patrols_and_keeps_its_deadline(spawn, ros_node, helsinki):
    """A patrol gets a lasso (its path: the way in, then one lap back to the lap's start); a
    search far past the deadline gets a 'search budget exhausted' error, and the next task is
    answered as usual."""
    wire = Wire(ros_node)
    planner = spawn(PLANNER, "--ros-args", "-p", "deadline:=0.3",
                    name="planner")
    spin_until(ros_node, lambda: ros_node.count_subscribers("/ltl/task") > 0, DISCOVERY_S,
               "the planner subscribed to /ltl/task")
    spin_until(ros_node, lambda: ros_node.count_subscribers("/map/graph") > 0, DISCOVERY_S,
               "the planner subscribed to /map/graph")
    wire.graph.publish(String(data=environment_to_json(helsinki)))

    patrol = "at_ateneum F G at_kinopalatsi F G &"
    wire.send(patrol, "patrol-1")
    result = wire.result("patrol-1")
    expected = plan(helsinki.graph, patrol, helsinki.home_cell)
    assert result["error"] is None and result["semantics"] == "infinite"
    assert result["cells"] == expected.cells and result["cycle"] == expected.cycle
    assert set(result["cycle_landmarks"]) >= {"Ateneum", "Kinopalatsi"}
    assert result["cycle_cost"] == pytest.approx(expected.cycle_cost)
    path = wire.path_for(result)
    assert len(path.poses) == len(result["cells"]) + len(result["cycle"])
    lap_start, lap_end = path.poses[len(result["cells"]) - 1], path.poses[-1]
    assert lap_start.pose.position == lap_end.pose.position

    names = sorted(helsinki.names)
    visits = " ".join(f"{p} F" for p in names[:8]) + " &" * 7
    others = " ".join(f"{p} F" for p in names[8:16]) + " &" * 7
    wire.send(f"{visits} {others} ! &", "heavy-1")  # 18 s to the optimum on this machine
    assert "search budget exhausted after" in wire.result("heavy-1")["error"]
    wire.send("at_porthania F", "after-1")
    assert wire.result("after-1")["landmarks"][-1] == "Porthania"
    assert planner.popen.poll() is None, planner.output()
