"""DDS between real processes: the pattern every multi-process test follows."""
from __future__ import annotations

import os

from std_msgs.msg import String

from ros_graph import python_script, spin_until

PUBLISHER = """
import rclpy, time
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('dds_test_talker')
pub = node.create_publisher(String, '/dds_test/chatter', 10)
i = 0
while rclpy.ok():
    pub.publish(String(data=f'hello {i}'))
    i += 1
    rclpy.spin_once(node, timeout_sec=0.05)
"""


def test_environment_keeps_traffic_on_this_host() -> None:
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 101


def test_string_crosses_process_boundary(spawn, ros_node) -> None:
    received: list[str] = []
    ros_node.create_subscription(String, "/dds_test/chatter", lambda m: received.append(m.data),
                                 10)
    talker = spawn(*python_script(PUBLISHER), name="talker")
    spin_until(ros_node, lambda: ros_node.count_publishers("/dds_test/chatter") > 0, 15,
               "the talker process to be discovered")
    spin_until(ros_node, lambda: len(received) >= 3, 10, "three messages from the talker")
    assert all(m.startswith("hello ") for m in received)
    assert talker.popen.poll() is None, talker.output()
