"""The `bridge` node as its own process with `drone-sitl` as another, over real DDS and real UDP:
a latched /map/graph (a real environment from osm_map_server), a /plan/path with its
/plan/result, and the node's /mission/status, /drone/fix, /drone/pose and /drone/status."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import networkx as nx
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import NavSatFix
from rcl_interfaces.srv import ListParameters
from std_msgs.msg import String
from std_srvs.srv import Trigger

from drone_bridge import interfaces
from ltl_planner_node.interfaces import path_cells
from ltl_planner_node.planner import plan
from drone_bridge.fence import FenceError, check_mission_clear, fence_items, fence_zones
from drone_bridge.mission import mission_from_path
from drone_bridge.vehicle import Vehicle
from osm_map_server.environment import load_environment
from osm_map_server.interfaces import check_keys, environment_to_json
from osm_map_server.ros_node import BURST_DEPTH
from ros_graph import LATCHED, shared_data, spin_until
from test_mission_protocol import SITL, free_udp_port

BRIDGE = str(Path(sys.executable).with_name("bridge"))
TIMEOUT = 90.0  # deadlines for a loaded machine; never asserted as durations


@pytest.fixture(scope="module")
def env():
    shared_data("rss2020-osm", "boston", "landmarks.json")
    return load_environment("boston")


class Graph:
    """The test's side of the graph: publishes map and plans, records what the bridge says."""

    def __init__(self, node, env):
        self.node, self.env = node, env
        self.map_pub = node.create_publisher(String, "/map/graph", LATCHED)
        self.path_pub = node.create_publisher(PathMsg, interfaces.PATH_TOPIC, 10)
        self.result_pub = node.create_publisher(String, interfaces.PLAN_RESULT_TOPIC,
                                                BURST_DEPTH)
        self.status: list[dict] = []
        self.drone: list[dict] = []
        self.fixes: list[NavSatFix] = []
        self.poses: list[PoseStamped] = []
        node.create_subscription(String, interfaces.MISSION_STATUS_TOPIC,
                                 lambda m: self.status.append(json.loads(m.data)), BURST_DEPTH)
        node.create_subscription(String, interfaces.DRONE_STATUS_TOPIC,
                                 lambda m: self.drone.append(json.loads(m.data)), 50)
        node.create_subscription(NavSatFix, interfaces.FIX_TOPIC, self.fixes.append, 50)
        node.create_subscription(PoseStamped, interfaces.POSE_TOPIC, self.poses.append, 50)
        self.map_pub.publish(String(data=environment_to_json(env)))

    def wait_link(self, state: str) -> None:
        spin_until(self.node, lambda: bool(self.drone) and self.drone[-1]["link"] == state,
                   TIMEOUT, f"/drone/status link {state!r}")

    def send_plan(self, plan_id: str, cells: list[int], sec: int, frame: str = "map",
                  cycle: list[int] | None = None, avoid: list[str] = ()) -> None:
        """/plan/result then /plan/path with the same stamp, as the planner does (a `cycle`:
        the plan is a lasso, its path the way in then one lap): the task is "eventually the
        last cell's landmark", and never each proposition in `avoid`."""
        spin_until(self.node, lambda: self.path_pub.get_subscription_count() > 0, TIMEOUT,
                   "the bridge subscribed to /plan/path")
        g = self.env.graph
        landmarks = lambda part: [g.nodes[c]["landmark"] for c in part  # noqa: E731
                                  if g.nodes[c]["landmark"]]
        goal = sorted(g.nodes[cells[-1]]["props"])[0] if g.nodes[cells[-1]]["props"] else "true"
        postfix = " ".join([goal, "F", *(f"{p} ! G &" for p in avoid)])
        result = {
            "id": plan_id, "postfix": postfix, "infix": postfix, "landmarks": landmarks(cells),
            "cells": cells, "cost": 1.0, "start": cells[0], "stamp": {"sec": sec, "nanosec": 7},
            "error": None, "superseded": False, "semantics": "infinite" if cycle else "finite",
            "cycle": cycle or [], "cycle_landmarks": landmarks(cycle or []),
            "cycle_cost": 1.0 if cycle else None, "optimal": True}
        self.result_pub.publish(String(data=json.dumps(result)))
        path = PathMsg()
        path.header.frame_id = frame
        path.header.stamp.sec, path.header.stamp.nanosec = sec, 7
        for cell in path_cells(result):
            pose = PoseStamped()
            pose.header = path.header
            pose.pose.position.x, pose.pose.position.y = map(float, g.nodes[cell]["enu"])
            path.poses.append(pose)
        self.path_pub.publish(path)

    def last(self, plan_id: str) -> dict | None:
        return next((s for s in reversed(self.status) if s["id"] == plan_id), None)

    def wait_state(self, plan_id: str, *states: str) -> dict:
        spin_until(self.node, lambda: (self.last(plan_id) or {}).get("state") in states,
                   TIMEOUT, f"mission {plan_id} in state {states}")
        return self.last(plan_id)


def start_sitl(spawn, env, port: int, *flags: str):
    lat, lon = env.graph.nodes[env.home_cell]["latlon"]
    return spawn(SITL, "--address", f"udpin:127.0.0.1:{port}", "--home", f"{lat},{lon},10",
                 *flags, name="drone-sitl")


def start(spawn, env, *sitl_flags: str, with_sitl: bool = True, **params):
    """drone-sitl (unless with_sitl is False) and the bridge pointed at it: (bridge, sitl,
    port)."""
    port = free_udp_port()
    sitl = start_sitl(spawn, env, port, *sitl_flags) if with_sitl else None
    args = {"mavlink_address": f"udpout:127.0.0.1:{port}", "altitude": 10.0,
            "connect_timeout": 5.0, "heartbeat_timeout": 1.5, **params}
    argv = [BRIDGE, "--ros-args"]
    for key, value in args.items():
        argv += ["-p", f"{key}:={value}"]
    return spawn(*argv, name="bridge"), sitl, port


def route_to(env, landmark) -> list[int]:
    return nx.shortest_path(env.graph, env.home_cell, landmark.cell)


def test_bridge_flies_a_plan_and_reports_progress(spawn, ros_node, env, tmp_path) -> None:
    plan_file = tmp_path / "mission.plan"
    bridge, _, _ = start(spawn, env, "--speedup", "50", plan_file=str(plan_file))
    graph = Graph(ros_node, env)
    graph.wait_link("connected")
    goal = env.landmarks[0]
    graph.send_plan("plan-1", route_to(env, goal), sec=100)
    status = graph.wait_state("plan-1", "done", "failed")
    assert status["state"] == "done" and status["error"] is None, (status, bridge.output())
    assert status["done"] and status["total"] >= 4
    check_keys(status, interfaces.MISSION_STATUS_KEYS, "/mission/status")
    # every item after home reached, in order; the landmark waypoint among them
    assert status["items_reached"] == list(range(1, status["total"]))
    assert status["landmarks_reached"][-1] == goal.name
    assert json.loads(plan_file.read_text())["fileType"] == "Plan"
    spin_until(ros_node, lambda: len(graph.fixes) >= 3 and graph.poses, TIMEOUT,
               "fix and pose messages")
    goal_lat, goal_lon = env.graph.nodes[goal.cell]["latlon"]
    assert abs(graph.fixes[-1].latitude - goal_lat) < 1e-4  # ~10 m: landed at the goal
    assert abs(graph.fixes[-1].longitude - goal_lon) < 1e-4
    assert graph.poses[-1].header.frame_id == "map"
    check_keys(graph.drone[-1], interfaces.DRONE_STATUS_KEYS, "/drone/status")
    # bad input gets an answer, never a crash
    graph.result_pub.publish(String(data="{not json"))
    graph.send_plan("odd-frame", route_to(env, goal), sec=101, frame="odom")
    failed = graph.wait_state("odd-frame", "failed")
    assert "frame" in failed["error"] and not failed["done"]
    assert bridge.popen.poll() is None, bridge.output()


def test_new_plan_replaces_the_running_one_and_the_link_comes_back(spawn, ros_node,
                                                                   env) -> None:
    bridge, sitl, port = start(spawn, env, "--speedup", "3")
    graph = Graph(ros_node, env)
    graph.wait_link("connected")
    by_distance = sorted(env.landmarks, key=lambda lm: nx.shortest_path_length(
        env.graph, env.home_cell, lm.cell, weight="length"))
    graph.send_plan("first", route_to(env, by_distance[-1]), sec=200)
    graph.wait_state("first", "flying")
    graph.send_plan("second", route_to(env, by_distance[0]), sec=201)
    graph.wait_state("first", "replaced")
    graph.wait_state("second", "flying")
    # the vehicle disappears mid-flight: link lost, the mission cannot finish
    sitl.stop()
    graph.wait_link("lost")
    assert graph.drone[-1]["error"]
    # not the stale "AUTO, armed" of before the outage: unknown, and how old the last word is
    assert (graph.drone[-1]["mode"], graph.drone[-1]["armed"]) == ("UNKNOWN", None)
    assert graph.drone[-1]["on_ground"] is None and graph.drone[-1]["age"] > 1.0
    assert "link lost at item" in graph.wait_state("second", "link_lost")["error"]
    # a vehicle comes back on the same port: the bridge reconnects by itself and flies again
    start_sitl(spawn, env, port, "--speedup", "50")
    graph.wait_link("connected")
    assert graph.drone[-1]["reconnects"] >= 1
    failed = graph.wait_state("second", "failed")
    assert "restarted" in failed["error"], (failed, bridge.output())  # boot clock went back
    graph.send_plan("third", route_to(env, by_distance[0]), sec=202)
    assert graph.wait_state("third", "done", "failed")["state"] == "done", bridge.output()
    assert bridge.popen.poll() is None, bridge.output()


def test_a_plan_sent_before_any_vehicle_is_flown_once_one_answers(spawn, ros_node, env) -> None:
    bridge, _, port = start(spawn, env, with_sitl=False)
    graph = Graph(ros_node, env)
    graph.wait_link("connecting")
    graph.send_plan("early", route_to(env, env.landmarks[0]), sec=300)
    assert graph.wait_state("early", "waiting_for_link")["error"] is None
    start_sitl(spawn, env, port, "--speedup", "50")
    graph.wait_link("connected")
    assert graph.wait_state("early", "done", "failed")["state"] == "done", bridge.output()
    assert graph.drone[-1]["reconnects"] == 0


def test_bridge_flies_a_patrol_as_a_looping_mission(spawn, ros_node, env, tmp_path) -> None:
    """A patrol of two landmarks, planned by the planner, flown for patrol_laps=2 laps on
    drone-sitl: the lap is flown by the vehicle's DO_JUMP, /mission/status counts 0, 1, 2."""
    plan_file = tmp_path / "patrol.plan"
    bridge, _, _ = start(spawn, env, "--speedup", "50", patrol_laps=2, plan_file=str(plan_file))
    graph = Graph(ros_node, env)
    graph.wait_link("connected")
    near = sorted(env.landmarks, key=lambda lm: nx.shortest_path_length(
        env.graph, env.home_cell, lm.cell, weight="length"))[:2]
    task = " ".join(f"{lm.proposition} F G" for lm in near) + " &"
    patrol = plan(env.graph, task, env.home_cell)
    assert patrol.cycle, "two places: a real lap"
    graph.send_plan("patrol-1", patrol.cells, sec=400, cycle=patrol.cycle)
    status = graph.wait_state("patrol-1", "done", "failed")
    assert status["state"] == "done", (status, bridge.output())
    check_keys(status, interfaces.MISSION_STATUS_KEYS, "/mission/status")
    assert (status["lap"], status["laps"]) == (2, 2)
    laps = [s["lap"] for s in graph.status if s["id"] == "patrol-1" and s["state"] == "flying"]
    assert laps == sorted(laps) and {1, 2} <= set(laps), laps
    assert "Jump 1/1" in bridge.output()  # the vehicle's STATUSTEXT: it took the jump once
    assert set(status["landmarks_reached"]) == {lm.name for lm in near}
    items = json.loads(plan_file.read_text())["mission"]["items"]
    jumps = [item for item in items if item["command"] == 177]
    assert len(jumps) == 1 and jumps[0]["params"][1] == 1  # repeated once: two laps
    assert bridge.popen.poll() is None, bridge.output()


def call(node, name: str) -> Trigger.Response:
    client = node.create_client(Trigger, name)
    spin_until(node, lambda: client.service_is_ready(), TIMEOUT, f"the {name} service")
    future = client.call_async(Trigger.Request())
    spin_until(node, future.done, TIMEOUT, f"the {name} answer")
    return future.result()


def clear_avoid_zone(env, cells: list[int], margin: float):
    """A landmark off the route whose fence (cells + margin) the route stays clear of."""
    mission = mission_from_path([env.graph.nodes[c]["enu"] for c in cells], env.frame, 10.0)
    for landmark in env.landmarks:
        zones = fence_zones(env, [landmark.proposition], margin)
        try:
            check_mission_clear(mission, zones)
        except FenceError:
            continue
        return landmark, zones
    pytest.skip("no landmark of this map lies clear of the route")


def test_avoid_clauses_become_a_fence_and_abort_and_return_home_work(spawn, ros_node,
                                                                     env) -> None:
    bridge, _, port = start(spawn, env, "--speedup", "4", fence_margin=3.0)
    graph = Graph(ros_node, env)
    graph.wait_link("connected")
    far = max(env.landmarks, key=lambda lm: nx.shortest_path_length(
        env.graph, env.home_cell, lm.cell, weight="length"))
    cells = route_to(env, far)
    avoided, zones = clear_avoid_zone(env, cells, 3.0)
    # ArduCopter's default FENCE_TYPE 7 brings a 300 m circle along: refused before arming
    graph.send_plan("too-far", cells, sec=399, avoid=[avoided.proposition])
    refused = graph.wait_state("too-far", "failed")["error"]
    assert "outside the vehicle's circle fence (FENCE_RADIUS 300 m" in refused, refused
    assert not graph.drone[-1]["armed"]
    other = Vehicle(f"udpout:127.0.0.1:{port}")  # as an operator would widen it
    other.connect(30.0)
    other.conn.mav.param_set_send(1, 1, b"FENCE_RADIUS", 5000.0, 9)
    spin_until(ros_node, lambda: other.read_param("FENCE_RADIUS") == 5000.0, TIMEOUT,
               "FENCE_RADIUS 5000")
    graph.send_plan("fenced", cells, sec=400, avoid=[avoided.proposition])
    flying = graph.wait_state("fenced", "flying")
    assert flying["fence_items"] == len(fence_items(zones)) > 0
    # the fence is on the vehicle: another ground station reads it back
    stored, _ = other.fence.download()
    assert len(stored) == len(fence_items(zones))
    assert all(a.same_as(b) for a, b in zip(fence_items(zones), stored))
    # /drone/abort holds (GUIDED); the mission ends "aborted" and its fence is taken off
    abort = call(ros_node, "/drone/abort")
    assert abort.success and "GUIDED" in abort.message, abort.message
    assert "hold requested" in graph.wait_state("fenced", "aborted")["error"]
    spin_until(ros_node, lambda: len(other.fence.download()[0]) == 0, TIMEOUT,
               "the fence to be cleared")
    other.close()
    home = call(ros_node, "/drone/return_home")
    assert home.success and "RTL" in home.message, home.message
    spin_until(ros_node, lambda: graph.drone[-1]["on_ground"] and not graph.drone[-1]["armed"],
               TIMEOUT, "the vehicle back home, landed and disarmed")
    home_lat, home_lon = env.graph.nodes[env.home_cell]["latlon"]
    assert abs(graph.drone[-1]["lat"] - home_lat) < 1e-4, graph.drone[-1]
    assert bridge.popen.poll() is None, bridge.output()


def test_navsatfix_carries_the_altitude_and_a_covariance(spawn, ros_node, env) -> None:
    start(spawn, env, "--speedup", "10")
    graph = Graph(ros_node, env)
    spin_until(ros_node, lambda: len(graph.fixes) >= 2, TIMEOUT, "/drone/fix")
    fix = graph.fixes[-1]
    assert fix.altitude == pytest.approx(10.0, abs=0.05)  # the SITL's home is at 10 m AMSL
    assert fix.position_covariance_type == NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    assert fix.position_covariance[0] == pytest.approx(0.3 ** 2)  # GPS_RAW_INT h_acc 300 mm
    assert fix.position_covariance[8] == pytest.approx(0.5 ** 2)


def test_the_signing_key_comes_from_a_file_and_is_no_parameter(spawn, ros_node, env,
                                                               tmp_path) -> None:
    key_file = tmp_path / "key"
    key_file.write_text(("42" * 32) + "\n")
    port = free_udp_port()
    start_sitl(spawn, env, port, "--signing-key", "42" * 32, "--signing-store",
               str(tmp_path / "store.json"))
    spawn(BRIDGE, "--ros-args", "-p", f"mavlink_address:=udpout:127.0.0.1:{port}",
          "-p", f"signing_key_file:={key_file}", name="bridge")
    graph = Graph(ros_node, env)
    graph.wait_link("connected")
    names = ros_node.create_client(ListParameters, "/bridge/list_parameters")
    spin_until(ros_node, names.service_is_ready, TIMEOUT, "the bridge's parameter service")
    future = names.call_async(ListParameters.Request())
    spin_until(ros_node, future.done, TIMEOUT, "the parameter list")
    listed = future.result().result.names
    assert "signing_key_file" in listed and "signing_key" not in listed
    bad = spawn(BRIDGE, "--ros-args", "-r", "__node:=bridge_bad", "-p",
                f"signing_key_file:={tmp_path / 'missing'}", name="bridge-bad")
    assert bad.popen.wait(timeout=TIMEOUT) != 0
    assert "signing_key_file" in bad.output() and "42" * 4 not in bad.output()


def test_the_bridge_flies_a_px4_vehicle_in_px4_modes(spawn, ros_node, env) -> None:
    bridge, _, _ = start(spawn, env, "--speedup", "50", "--autopilot", "px4",
                         "--request-style", "px4")
    graph = Graph(ros_node, env)
    graph.wait_link("connected")
    graph.send_plan("px4", route_to(env, env.landmarks[0]), sec=500)
    status = graph.wait_state("px4", "done", "failed")
    assert status["state"] == "done", (status, bridge.output())
    assert status["items_reached"] == list(range(status["total"]))  # no home item on PX4
    assert status["landmarks_reached"][-1] == env.landmarks[0].name
    modes = {d["mode"] for d in graph.drone}
    assert graph.drone[-1]["autopilot"] == "PX4" and "AUTO.MISSION" in modes, modes
