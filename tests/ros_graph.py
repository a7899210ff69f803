"""The one home of multi-process ROS test plumbing: start real node processes in this run's
domain, talk to them from an in-test node, wait on conditions with deadlines (never fixed
sleeps), and end every process a test started."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator, Sequence

import pytest
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = ROOT.parent / "shared" / "data"
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


def shared_data(*parts: str) -> Path:
    """A path under ../shared/data, or skip the test with the reason when it is absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"needs {path} (the shared data set is not on this machine)")
    return path


class Process:
    """A child process in its own process group, with its output kept in a log file."""

    def __init__(self, argv: Sequence[str], log: Path, env: dict[str, str] | None = None,
                 stdin: str | None = None):
        """``stdin``: text the process reads on its standard input (then end of file)."""
        self.argv = list(argv)
        self.log_path = log
        self._log = open(log, "w")
        self.popen = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.PIPE if stdin is not None else None,
                                      env=env or dict(os.environ), start_new_session=True)
        if stdin is not None:
            self.popen.stdin.write(stdin.encode())
            self.popen.stdin.close()

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self, timeout: float = 5.0) -> int:
        """SIGINT, then SIGKILL after a deadline; always reaps the process."""
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        self._log.close()
        return self.popen.returncode


@pytest.fixture
def spawn(tmp_path: Path) -> Iterator[Callable[..., Process]]:
    """Start processes for a test; all are stopped when it ends, pass or fail."""
    started: list[Process] = []

    def start(*argv: str, name: str | None = None, env: dict[str, str] | None = None) -> Process:
        name = name or Path(argv[0]).name
        proc = Process(argv, tmp_path / f"{name}-{len(started)}.log", env)
        started.append(proc)
        return proc

    yield start
    for proc in reversed(started):
        proc.stop()


def python_script(code: str) -> list[str]:
    return [sys.executable, "-c", code]


@pytest.fixture
def ros_node() -> Iterator[Node]:
    """An rclpy node in the test process, in this run's domain."""
    rclpy.init()
    node = rclpy.create_node(f"test_{os.getpid()}")
    yield node
    node.destroy_node()
    rclpy.shutdown()


def spin_until(node: Node, condition: Callable[[], bool], timeout: float,
               what: str = "condition") -> None:
    """Spin the node until condition() holds; fail the test with `what` after the deadline."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")
        rclpy.spin_once(node, timeout_sec=0.05)
