"""map_server as a real process over real DDS: the latched graph reaches a late subscriber;
bad input ends the process with one clear error line."""
from __future__ import annotations

import sys
import time

import networkx as nx
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from osm_map_server.environment import load_environment
from osm_map_server.interfaces import (GRAPH_TOPIC, LATCHED_QOS, MARKERS_TOPIC,
                                       environment_from_json)
from ros_graph import spin_until

MAP_SERVER = [sys.executable, "-m", "osm_map_server.node", "--ros-args"]


def test_late_subscriber_gets_the_latched_graph_and_markers(spawn, ros_node) -> None:
    server = spawn(*MAP_SERVER, "-p", "environment:=helsinki", "-p", "n_seeds:=120",
                   name="map_server")
    spin_until(ros_node, lambda: "published on" in server.output(), 60,
               "map_server to publish the graph")
    graphs: list[str] = []
    markers: list[MarkerArray] = []
    # subscribed only now, after the one and only publication
    ros_node.create_subscription(String, GRAPH_TOPIC, lambda m: graphs.append(m.data),
                                 LATCHED_QOS)
    ros_node.create_subscription(MarkerArray, MARKERS_TOPIC, markers.append, LATCHED_QOS)
    spin_until(ros_node, lambda: graphs and markers, 30, "the latched graph and markers")
    env = environment_from_json(graphs[0])
    local = load_environment("helsinki", n_seeds=120)
    assert env.landmarks == local.landmarks
    assert nx.utils.graphs_equal(env.graph, local.graph)
    namespaces = {m.ns for m in markers[0].markers}
    assert namespaces == {"cells", "landmarks", "labels"}
    labels = {m.text for m in markers[0].markers if m.ns == "labels"}
    assert labels == {lm.name for lm in local.landmarks}
    assert all(m.header.frame_id == "map" for m in markers[0].markers)
    assert server.popen.poll() is None, server.output()


def _wait_exit(process, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    while process.popen.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    assert process.popen.poll() is not None, "map_server did not exit on bad input"
    return process.popen.returncode


def test_bad_input_exits_with_one_clear_error(spawn, tmp_path) -> None:
    corrupt = tmp_path / "corrupt.osm.pbf"
    corrupt.write_bytes(b"definitely not protobuf" * 10)
    cases = [
        (["environment:=atlantis"], "unknown environment 'atlantis'"),
        ([f"environment:={tmp_path / 'missing.osm'}"], "does not exist"),
        ([f"environment:={corrupt}", "center:=60.17,24.94", "radius:=300.0"],
         "cannot read OSM file"),
        (["environment:=helsinki", "center:=0.0,0.0"], "only 0 landmark"),
        (["environment:=helsinki", "center:=north"], "center must be 'LAT,LON'"),
        (["environment:=helsinki", "radius:=90000.0"], "radius"),
    ]
    servers = []
    for params, message in cases:  # all at once: each exits by itself
        argv = [*MAP_SERVER]
        for p in params:
            argv += ["-p", p]
        servers.append((spawn(*argv, name="bad_map_server"), message))
    for server, message in servers:
        assert _wait_exit(server) == 1
        output = server.output()
        assert message in output, output
        assert "Traceback" not in output, output
        assert sum("ERROR" in line for line in output.splitlines()) == 1, output
