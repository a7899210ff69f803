"""The graph's shared node plumbing: parameter descriptors and the init/spin/shutdown of `main()`.

It lives in osm_map_server because that is the package every other package of the graph already
depends on, so sharing it adds no dependency (and no cycle).
"""
from __future__ import annotations

import sys
import time
from typing import Callable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher

DISCOVERY_GRACE = 5.0
"""Seconds after a node starts during which its peers may still be discovering it."""


def parameter(description: str, *, floats: tuple[float, float] | None = None,
              ints: tuple[int, int] | None = None,
              read_only: bool = True) -> ParameterDescriptor:
    """A descriptor with an optional inclusive range; the type is left to rclpy, which infers it
    from the default value at declaration."""
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if floats is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=floats[0], to_value=floats[1], step=0.0)]
    if ints is not None:
        descriptor.integer_range = [IntegerRange(from_value=ints[0], to_value=ints[1], step=1)]
    return descriptor


def run_node(make_node: Callable[[], Node], name: str,
             startup_errors: tuple[type[BaseException], ...] = (),
             executor: Callable[[], Executor] = SingleThreadedExecutor) -> None:
    """Init rclpy, build the node and spin it (in `executor`: a node whose services wait
    for another thread runs a MultiThreadedExecutor) until Ctrl-C or an external shutdown.

    A startup error (a parameter out of its range or of the wrong type, or one of
    `startup_errors`, raised while building the node) becomes one "cannot start: ..." error
    line from the logger `name` and exit status 1, not a traceback.
    The node is always destroyed and rclpy always shut down."""
    rclpy.init()
    try:
        try:
            node = make_node()
        except (ParameterException, *startup_errors) as err:
            rclpy.logging.get_logger(name).error(f"cannot start: {err}")
            sys.exit(1)
        try:
            rclpy.spin(node, executor=executor())
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def wait_for_subscribers(publisher: Publisher, until: float) -> bool:
    """Wait, until the monotonic time `until` at most, for the publisher to match a subscriber.

    A message published before discovery has matched its readers is lost (volatile QoS): this
    is how the first task after start-up would vanish between parser and planner. Nodes wait
    only within their first DISCOVERY_GRACE seconds, so a graph without the subscriber (a
    parser run alone) is not slowed down for good. The matched count is kept by the DDS
    threads, so waiting needs no spinning."""
    while publisher.get_subscription_count() == 0 and time.monotonic() < until:
        time.sleep(0.01)
    return publisher.get_subscription_count() > 0
