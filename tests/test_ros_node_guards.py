"""The shared guards of every node, with a real rclpy node: a guarded callback turns an exception
into one log line and an answer, the bounded worker hands work off the executor and says when it
is full, and a node's spin outlives an error that reaches the executor."""
from __future__ import annotations

import threading
import time

from rclpy.executors import SingleThreadedExecutor

from osm_map_server import ros_node as plumbing
from osm_map_server.ros_node import BoundedWorker, guarded, one_line


def test_a_guarded_callback_logs_and_answers_instead_of_raising(ros_node) -> None:
    answered = []
    callback = guarded(ros_node, "/topic", lambda msg: 1 / 0,
                       lambda msg, err: answered.append((msg, type(err).__name__)))
    callback("message")  # does not raise
    assert answered == [("message", "ZeroDivisionError")]


def test_one_line_names_the_error_and_where_it_was_raised() -> None:
    try:
        {}["missing"]
    except KeyError as err:
        line = one_line(err)
    assert line.startswith("KeyError: 'missing' (at test_ros_node_guards.py:") and "\n" not in line


def test_the_worker_runs_items_in_order_reports_errors_and_refuses_when_full(ros_node) -> None:
    started, release, done, failed = threading.Event(), threading.Event(), [], []

    def handle(item: int) -> None:
        started.set()
        release.wait(10)
        if item == 2:
            raise ValueError("bad item")
        done.append(item)

    worker = BoundedWorker(ros_node, "work", handle, lambda item, err: failed.append(item), 2)
    assert worker.submit(1)
    assert started.wait(10)  # item 1 in hand: two more may wait, the fourth is refused
    assert [worker.submit(n) for n in (2, 3, 4)] == [True, True, False]
    release.set()
    deadline = time.monotonic() + 30
    while len(done) + len(failed) < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    worker.stop(timeout=10)
    assert done == [1, 3] and failed == [2]


def test_spinning_resumes_after_an_error_reaches_the_executor(ros_node) -> None:
    calls = []

    def tick() -> None:
        calls.append(len(calls))
        if len(calls) == 1:
            raise RuntimeError("not guarded")
        raise KeyboardInterrupt  # the second call ends the spin, as Ctrl-C would

    ros_node.create_timer(0.01, tick)
    executor = SingleThreadedExecutor()
    plumbing._spin(ros_node, executor, ros_node.get_logger())  # what run_node spins with
    executor.shutdown()
    assert calls == [0, 1]
