"""The parser node: /instruction (English) -> /ltl/result (JSON) and /ltl/task (postfix LTL).

Every instruction gets one /ltl/result with its id; a good parse is then followed by its postfix
on /ltl/task. Bad input, an unknown environment or a model that will not load give error results,
and the node keeps serving. Parsing runs on a worker thread behind a bounded queue, so a burst
never backs up in DDS: an instruction that finds `max_queued` others waiting is answered at once
with a "busy" error.
"""
from __future__ import annotations

import time
from pathlib import Path

from rclpy.node import Node
from std_msgs.msg import String

from ltl_parser_node.interfaces import (DEFAULT_BEAM, INSTRUCTION_TOPIC, MAX_INSTRUCTION_CHARS,
                                        RESULT_TOPIC, TASK_TOPIC, InstructionService,
                                        model_dir_for, result_to_json)
from osm_map_server.locations import FolderNotFound
from osm_map_server.ros_node import (BURST_DEPTH, DISCOVERY_GRACE, BoundedWorker, guarded,
                                     one_line, parameter, run_node, wait_for_subscribers)

NODE_NAME = "parser"  # its name standalone and in bringup.py (--only, params-file section)
MAX_BEAM = 100
DEFAULT_MAX_QUEUED = BURST_DEPTH


def load_service(environment: str, model_dir: str, beam: int,
                 max_chars: int) -> tuple[InstructionService, Path | None]:
    """The environment and its model, and the model's folder; a failure of either becomes the
    answer to every request."""
    from osm_map_server.environment import MapError, load_environment
    try:
        env = load_environment(environment)
    except MapError as exc:
        return InstructionService.unavailable(
            f"environment {environment!r} failed to load: {exc}"), None
    try:
        directory = Path(model_dir) if model_dir else model_dir_for(env.name)
    except FolderNotFound as exc:
        return InstructionService.unavailable(f"no model for {env.name!r}: {exc}"), None
    return InstructionService.load(directory, env, beam=beam, max_chars=max_chars), directory


class ParserNode(Node):
    """Parses each /instruction with the model of its environment."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        environment = self.declare_parameter("environment", "helsinki", parameter(
            "Environment: a registry name (helsinki, boston, ...), an OSM file or a "
            "landmarks.json path; gives the landmark names and aliases")).value
        model_dir = self.declare_parameter("model_dir", "", parameter(
            "Model directory; empty means <models>/<environment>, <models> being "
            "$DRONE_LTL_MODELS, else an install's share/ltl_parser_node/models, else the "
            "repository's models/")).value
        beam = self.declare_parameter("beam_size", DEFAULT_BEAM, parameter(
            "Beam width of the type-constrained decoder (also the n-best size)",
            ints=(1, MAX_BEAM))).value
        max_chars = self.declare_parameter(
            "max_instruction_chars", MAX_INSTRUCTION_CHARS, parameter(
                "Longest instruction accepted, in characters; longer ones get an error result",
                ints=(1, MAX_INSTRUCTION_CHARS))).value
        max_queued = self.declare_parameter("max_queued", DEFAULT_MAX_QUEUED, parameter(
            "Instructions waiting to be parsed at most; one more is answered at once with a "
            "'busy' error result", ints=(1, 100_000))).value
        self.service, directory = load_service(environment, model_dir, beam, max_chars)
        if self.service.load_error:
            self.get_logger().error(f"{self.service.load_error}; every instruction will get "
                                    "this error")
        self.result_pub = self.create_publisher(String, RESULT_TOPIC, BURST_DEPTH)
        self.task_pub = self.create_publisher(String, TASK_TOPIC, BURST_DEPTH)
        self.worker: BoundedWorker[tuple[str, str]] = BoundedWorker(
            self, "parse", self._answer, self._internal_error, max_queued)
        self.create_subscription(String, INSTRUCTION_TOPIC, guarded(
            self, INSTRUCTION_TOPIC, self.on_instruction,
            lambda msg, err: self._internal_error((msg.data, self.service.next_id()), err)),
            BURST_DEPTH)
        self.discovered_by = time.monotonic() + DISCOVERY_GRACE
        self.get_logger().info(f"parser ready: environment {environment!r}, model {directory}, "
                               f"beam {beam}")

    def on_instruction(self, msg: String) -> None:
        """Queue the instruction with its default id, or answer "busy" when the queue is full."""
        job = (msg.data, self.service.next_id())
        if not self.worker.submit(job):
            self._publish(self.service.refuse(
                *job, f"busy: {self.worker.capacity} instructions are waiting to be parsed; "
                "this one was not parsed, send it again later"))

    def _answer(self, job: tuple[str, str]) -> None:
        self._publish(self.service.answer(*job))

    def _internal_error(self, job: tuple[str, str], err: Exception) -> None:
        self._publish(self.service.refuse(*job, f"internal parser error: {one_line(err)}"))

    def _publish(self, result: dict) -> None:
        wait_for_subscribers(self.task_pub, self.discovered_by)  # the planner, at start-up
        self.result_pub.publish(String(data=result_to_json(result)))
        if result["error"] is None and result["dry_run"]:
            self.get_logger().info(f"{result['id']}: {result['postfix']} (dry run: not sent)")
        elif result["error"] is None:
            self.task_pub.publish(String(data=result["postfix"]))
            self.get_logger().info(f"{result['id']}: {result['postfix']}")
        else:
            self.get_logger().warning(f"{result['id']}: {result['error']:.300}")

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()


def main() -> None:
    run_node(ParserNode, NODE_NAME)
