"""The map server node: builds an environment once and publishes it latched, as JSON on
/map/graph and as RViz markers on /map/markers.

    map_server --ros-args -p environment:=helsinki -p n_seeds:=500
    map_server --ros-args -p environment:=map.osm -p center:=60.17,24.94 -p radius:=300
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from geometry_msgs.msg import Point
from rclpy.node import Node
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from osm_map_server.environment import (MAX_SEEDS, RADIUS_RANGE, Environment, MapError,
                                        load_environment, parse_center)
from osm_map_server.interfaces import (GRAPH_TOPIC, LATCHED_QOS, MAP_FRAME, MARKERS_TOPIC,
                                       environment_to_json)
from osm_map_server.ros_node import parameter, run_node

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time

NODE_NAME = "map_server"  # its name standalone and in bringup.py (--only, params-file section)
LANDMARK_COLOUR = ColorRGBA(r=0.85, g=0.15, b=0.1, a=1.0)
BORDER_COLOUR = ColorRGBA(r=0.3, g=0.3, b=0.35, a=0.8)
LABEL_COLOUR = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)


def environment_markers(env: Environment, stamp: Time) -> MarkerArray:
    """Cell borders (one line list), a sphere and a label per landmark, in frame "map"."""
    def marker(ns: str, ident: int, kind: int) -> Marker:
        m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD)
        m.header.frame_id, m.header.stamp = MAP_FRAME, stamp
        m.pose.orientation.w = 1.0
        return m

    borders = marker("cells", 0, Marker.LINE_LIST)
    borders.scale.x, borders.color = 1.0, BORDER_COLOUR
    for _, outline in env.graph.nodes(data="polygon"):
        for (e0, n0), (e1, n1) in zip(outline, outline[1:] + outline[:1]):
            borders.points += [Point(x=e0, y=n0), Point(x=e1, y=n1)]
    out = [borders]
    for i, lm in enumerate(env.landmarks):
        east, north = env.graph.nodes[lm.cell]["enu"]
        sphere = marker("landmarks", i, Marker.SPHERE)
        sphere.pose.position = Point(x=east, y=north, z=2.0)
        sphere.scale.x = sphere.scale.y = sphere.scale.z = 8.0
        sphere.color = LANDMARK_COLOUR
        label = marker("labels", i, Marker.TEXT_VIEW_FACING)
        label.pose.position = Point(x=east, y=north, z=14.0)
        label.scale.z, label.color, label.text = 8.0, LABEL_COLOUR, lm.name
        out += [sphere, label]
    return MarkerArray(markers=out)


class MapServer(Node):
    """Loads the environment named by its parameters and publishes it once, latched."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.declare_parameter("environment", "helsinki", parameter(
            "registry name (helsinki, boston, ...), .osm/.osm.pbf file or landmarks.json"))
        self.declare_parameter("center", "", parameter(
            "region centre 'LAT,LON' (empty: the environment's own; OSM files need one)"))
        self.declare_parameter("radius", 0.0, parameter(
            "region radius / half side in metres (0: the environment's own)",
            floats=(0.0, RADIUS_RANGE[1])))
        self.declare_parameter("n_seeds", -1, parameter(
            "random Voronoi seed points (-1: from the environment's cell size)",
            ints=(-1, MAX_SEEDS)))
        self.declare_parameter("seed", 0, parameter(
            "random seed of the seed points", ints=(0, 2**31 - 1)))
        self.declare_parameter("registry", "", parameter(
            "extra registry YAML file of environments (empty: none)"))
        value = self._parameter
        self.env = load_environment(
            value("environment"), center=parse_center(value("center")),
            radius=value("radius") or None,
            n_seeds=None if value("n_seeds") < 0 else value("n_seeds"), seed=value("seed"),
            registry=value("registry") or None)
        self.graph_pub = self.create_publisher(String, GRAPH_TOPIC, LATCHED_QOS)
        self.markers_pub = self.create_publisher(MarkerArray, MARKERS_TOPIC, LATCHED_QOS)
        self.graph_pub.publish(String(data=environment_to_json(self.env)))
        self.markers_pub.publish(environment_markers(self.env, self.get_clock().now().to_msg()))
        self.get_logger().info(
            f"environment {self.env.name!r}: {len(self.env.landmarks)} landmarks, "
            f"{self.env.graph.number_of_nodes()} cells, {self.env.graph.number_of_edges()} "
            f"edges, home cell {self.env.home_cell}; published on {GRAPH_TOPIC} and "
            f"{MARKERS_TOPIC}")

    def _parameter(self, name: str):
        return self.get_parameter(name).value


def main() -> None:
    run_node(MapServer, NODE_NAME, startup_errors=(MapError,))


if __name__ == "__main__":
    main()
