"""The graph's shared node plumbing: parameter descriptors, the init/spin/shutdown of `main()`,
and what keeps a node serving whatever it is sent: guarded callbacks, a bounded worker thread for
long jobs, and queue depths that hold a whole burst.

It lives in osm_map_server because that is the package every other package of the graph already
depends on, so sharing it adds no dependency (and no cycle).
"""
from __future__ import annotations

import queue
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Generic, TypeVar

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.publisher import Publisher

DISCOVERY_GRACE = 5.0
"""Seconds after a node starts during which its peers may still be discovering it."""
BURST_DEPTH = 1000
"""History depth of the instruction, task and result topics, on both ends: deeper than any
burst the graph answers in full, so DDS never drops a message unseen (a slow reader with depth
10 lost 289 of 300 instructions sent in 0.6 s). Beyond what the nodes' bounded queues hold,
each message is still answered, with a "busy" error."""

Item = TypeVar("Item")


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


def one_line(err: BaseException) -> str:
    """An exception as one log line: type, message, and where it was raised (no traceback)."""
    frames = traceback.extract_tb(err.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(err).__name__}: {err}{where}"


def guarded(node: Node, what: str, callback: Callable[..., Any],
            on_error: Callable[..., Any] | None = None) -> Callable[..., None]:
    """The callback, with any exception it raises logged as one error line and passed to
    `on_error(*args, err)` (to answer with an error result that carries the message's id)
    instead of reaching the executor, which would end the node."""
    def run(*args: Any) -> None:
        try:
            callback(*args)
        except Exception as err:  # noqa: BLE001 - one bad message must not stop the node
            node.get_logger().error(f"{what}: unexpected {one_line(err)}")
            if on_error is not None:
                try:
                    on_error(*args, err)
                except Exception as again:  # noqa: BLE001
                    node.get_logger().error(f"{what}: answering the error failed too: "
                                            f"{one_line(again)}")
    return run


class BoundedWorker(Generic[Item]):
    """One thread that handles queued items in order, so that a long job (a search, a parse)
    never blocks the executor that takes messages off DDS. At most `capacity` items wait;
    `submit` returns False when they are all taken, so the caller can answer "busy" at once.
    An exception from `handle` is logged and passed to `on_error(item, err)`; the thread
    carries on."""

    def __init__(self, node: Node, name: str, handle: Callable[[Item], None],
                 on_error: Callable[[Item, Exception], None], capacity: int):
        self.capacity = capacity
        self._queue: queue.Queue = queue.Queue(maxsize=capacity)
        self._handle = guarded(node, name, handle, on_error)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, item: Item) -> bool:
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            return False
        return True

    def stop(self, timeout: float = 2.0) -> None:
        """Let the item in hand finish (up to `timeout`); items still waiting are not handled."""
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                break
        try:
            self._queue.put(None, timeout=timeout)
        except queue.Full:
            return
        self._thread.join(timeout)

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            self._handle(item)


def run_node(make_node: Callable[[], Node], name: str,
             startup_errors: tuple[type[BaseException], ...] = (),
             executor: Callable[[], Executor] = SingleThreadedExecutor) -> None:
    """Init rclpy, build the node and spin it (in `executor`: a node whose services wait
    for another thread runs a MultiThreadedExecutor) until Ctrl-C or an external shutdown.

    A startup error (a parameter out of its range or of the wrong type, or one of
    `startup_errors`, raised while building the node) becomes one "cannot start: ..." error
    line from the logger `name` and exit status 1, not a traceback. Once running, an error
    that reaches the executor (callbacks should be `guarded`; this is the last line) is logged
    and spinning resumes: only Ctrl-C or a shutdown ends the node. The node is always
    destroyed and rclpy always shut down."""
    rclpy.init()
    try:
        try:
            node = make_node()
        except (ParameterException, *startup_errors) as err:
            rclpy.logging.get_logger(name).error(f"cannot start: {err}")
            sys.exit(1)
        try:
            _spin(node, executor(), rclpy.logging.get_logger(name))
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def _spin(node: Node, executor: Executor, logger: RcutilsLogger) -> None:
    while True:
        try:
            rclpy.spin(node, executor=executor)
            return
        except (KeyboardInterrupt, ExternalShutdownException):
            return
        except Exception as err:  # noqa: BLE001 - never exit on one message
            if not node.context.ok():
                return
            logger.error(f"unexpected {one_line(err)}; still serving")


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
