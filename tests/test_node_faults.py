"""One bad message never stops a node or the graph (real processes, real DDS): every message that
once killed a node (fuzz_inputs.KILLERS and the instruction killers of issue 12) is sent on
every topic each node reads; each node keeps running without a traceback, answers what carries
an id with an error under that id, and then serves a good message as before."""
from __future__ import annotations

import json

import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from sensor_msgs.msg import NavSatFix
from std_msgs.msg import String

import bringup
from fuzz_inputs import ID_KILLERS, KILLERS, LONE_SURROGATE, instruction_killers
from osm_map_server.environment import load_environment
from osm_map_server.interfaces import environment_to_json
from osm_map_server.ros_node import BURST_DEPTH
from ros_graph import LATCHED, spin_until
from test_bridge_node import Graph as BridgeWire
from test_bridge_node import route_to, start
from test_bringup import start_bringup, wait_output
from test_parser_node import Client, build_tiny_model, envelope, start_parser
from test_planner_node import PLANNER, Wire

ANSWER_S = 60.0


@pytest.fixture(scope="module")
def helsinki():
    return load_environment("helsinki")


def healthy(proc) -> None:
    """The process still runs and has logged no traceback."""
    out = proc.output()
    assert proc.popen.poll() is None, out[-3000:]
    assert "Traceback" not in out, out[-3000:]


def send_maps_one_by_one(node, proc, marker: str) -> None:
    """Each killer on /map/graph, the next only once the node has logged refusing the last
    (a latched topic keeps one message: sent together, most would never be read)."""
    pub = node.create_publisher(String, "/map/graph", LATCHED)
    for n, raw in enumerate(KILLERS.values(), 1):
        pub.publish(String(data=raw))
        spin_until(node, lambda: proc.output().count(marker) >= n or proc.popen.poll()
                   is not None, ANSWER_S, f"the node to refuse bad map {n}")
    node.destroy_publisher(pub)


def test_parser_answers_every_killer_and_keeps_parsing(spawn, ros_node, tmp_path) -> None:
    proc = start_parser(spawn, "environment:=helsinki",
                        f"model_dir:={build_tiny_model(tmp_path / 'model')}", "beam_size:=3")
    client = Client(ros_node)
    client.wait_for_parser(proc)
    with_ids = instruction_killers("k")
    messages = [*KILLERS.values(), *with_ids.values(), *ID_KILLERS]
    for raw in messages:
        client.pub.publish(String(data=raw))
    spin_until(ros_node, lambda: len(client.results) >= len(messages), ANSWER_S,
               "an answer to every killer")
    ids = [r["id"] for r in client.results]
    assert set(with_ids) <= set(ids)
    assert len(ids) == len(messages)  # one answer each (two killers share the id U+FFFD)
    by_id = {r["id"]: r for r in client.results}
    assert all(by_id[i]["error"] for i in with_ids)
    assert sum(1 for r in client.results if r["error"] is None) <= len(ID_KILLERS)
    assert "malformed text" in by_id["k-1"]["error"]  # the lone surrogate, echoed publishably
    assert "\ufffd" in by_id["k-1"]["instruction"]
    assert "unreadable instruction JSON" in by_id["k-3"]["error"]
    good = client.ask(envelope("after", "From the Ateneum fly to Porthania"), "after")
    assert good["error"] is None
    healthy(proc)


def test_planner_survives_killers_on_all_its_topics(spawn, ros_node, helsinki) -> None:
    wire = Wire(ros_node)
    planner = spawn(PLANNER, "--ros-args", "-p", "id_wait:=2.0", name="planner")
    for topic in ("/ltl/task", "/ltl/result", "/map/graph", "/drone/fix", "/mission/status"):
        spin_until(ros_node, lambda t=topic: ros_node.count_subscribers(t) > 0, ANSWER_S,
                   f"the planner subscribed to {topic}")
    wire.graph.publish(String(data=environment_to_json(helsinki)))
    wire.send("at_porthania F", "first")
    assert wire.result("first")["error"] is None  # it has the map

    send_maps_one_by_one(ros_node, planner, "ignoring a bad /map/graph")
    for raw in KILLERS.values():
        for pub in (wire.parse, wire.mission):
            pub.publish(String(data=raw))
        wire.task.publish(String(data=raw))  # each a task: answered with an error
    for lat, lon in ((float("nan"), 1e300), (95.0, 500.0)):  # no fix on Earth: not a start
        wire.fix.publish(NavSatFix(latitude=lat, longitude=lon))
    spin_until(ros_node, lambda: len(wire.results) >= 1 + len(KILLERS), ANSWER_S,
               "an answer to every killer task")
    assert all(r["error"] for r in wire.results[1:])

    # A parser result whose id is a lone surrogate: the plan carries it, publishably.
    wire.parse.publish(String(data=json.dumps({"id": "x", "postfix": "at_ateneum F"})
                              .replace('"x"', f'"{LONE_SURROGATE}"')))
    wire.task.publish(String(data="at_ateneum F"))
    assert wire.result("\ufffd")["landmarks"][-1] == "Ateneum"
    wire.send("at_kaisa_talo F", "after")
    after = wire.result("after")
    assert after["error"] is None  # still on the good map
    assert after["start"] == helsinki.home_cell
    healthy(planner)


def test_bridge_survives_killers_and_bad_paths(spawn, ros_node, helsinki) -> None:
    wire = BridgeWire(ros_node, helsinki)
    bridge, _, _ = start(spawn, helsinki)
    wire.wait_link("connected")
    spin_until(ros_node, lambda: wire.result_pub.get_subscription_count() > 0, ANSWER_S,
               "the bridge subscribed to /plan/result")
    send_maps_one_by_one(ros_node, bridge, "ignoring /map/graph")
    for raw in KILLERS.values():
        wire.result_pub.publish(String(data=raw))
    for sec, (x, y) in enumerate([(float("nan"), 0.0), (1e300, 0.0), (0.0, float("inf"))], 1):
        bad = PathMsg()
        bad.header.frame_id, bad.header.stamp.sec = "map", sec
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y = x, y
        bad.poses.append(pose)
        wire.path_pub.publish(bad)
        spin_until(ros_node, lambda s=sec: any(
            st["id"] == f"path-{s}.000000000" and st["state"] == "failed" for st in wire.status),
            ANSWER_S, f"bad path {sec} reported failed")
    assert "is not on a map" in wire.last("path-1.000000000")["error"]
    goal = helsinki.landmark("Ateneum")
    wire.send_plan("good-after", route_to(helsinki, goal), 100)
    assert wire.wait_state("good-after", "flying", "done")["error"] is None
    healthy(bridge)


def test_bringup_ignores_bad_messages_and_keeps_the_graph(tmp_path) -> None:
    proc = start_bringup(tmp_path / "run", "--only", "map_server")
    sup = bringup.Supervisor(None)
    try:
        wait_output(sup, proc, "graph ready", 150)
        topics = ("/drone/status", "/ltl/result", "/plan/result", "/mission/status")
        pubs = [sup.node.create_publisher(String, topic, BURST_DEPTH) for topic in topics]
        sup.spin_until(lambda: all(p.get_subscription_count() >= 2 for p in pubs), 30,
                       "bringup's supervisor on every topic it reads")  # its and this test's
        for raw in KILLERS.values():
            for pub in pubs:
                pub.publish(String(data=raw))
        sup.spin_until(lambda: proc.output().count("ignoring a bad message") >=
                       len(topics) * len(KILLERS) or proc.popen.poll() is not None, ANSWER_S,
                       "bringup to log every bad message")
        healthy(proc)
    finally:
        sup.close()
        assert proc.stop(timeout=30) == 130
    assert "every node stopped" in proc.output()
