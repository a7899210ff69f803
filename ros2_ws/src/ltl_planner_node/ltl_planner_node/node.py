"""The planner node: postfix LTL tasks on /ltl/task -> the cheapest path (or, for a patrol, lasso)
on the latched map graph, as /plan/result (JSON, first) and /plan/path (nav_msgs/Path, frame
"map", ENU metres).

    planner --ros-args -p map_timeout:=10.0 -p deadline:=2.0

A search stops at `deadline` seconds or `max_expansions` product states, whichever comes first:
the task then gets the best lasso found (optimal=false) or a "search budget exhausted after N s"
error result.

Every task gets exactly one result with its instruction id: the id comes from the parser's
/ltl/result with the same postfix (published just before the task; a task waits up to
`id_wait` seconds for it, then gets its own id "task-<n>"). A task that arrives before the map
waits up to `map_timeout` seconds, then gets an error result. The start is the cell of the last
/drone/fix, or the map's home cell before any fix. A new plan replaces the one being flown (the
last one published, until /mission/status reports its mission ended): the old plan's result is
published again with superseded=true, just before the new one. A task with
no plan (malformed, unknown landmark, unsatisfiable) gets an error result and leaves the plan
being flown alone.

Searches run on a worker thread behind a bounded queue, so the executor keeps taking tasks and
ids off DDS however long a search takes; a task that finds `max_queued` tasks waiting is
answered at once with a "busy" error result.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import NavSatFix, NavSatStatus
from std_msgs.msg import String

from osm_map_server.environment import Environment, MapError, is_latlon
from osm_map_server.interfaces import GRAPH_TOPIC, LATCHED_QOS, MAP_FRAME, environment_from_json
from osm_map_server.ros_node import (BURST_DEPTH, DISCOVERY_GRACE, BoundedWorker, guarded,
                                     one_line, parameter, run_node, wait_for_subscribers)

from . import ltl
from .interfaces import (FIX_TOPIC, MISSION_STATUS_TOPIC, PARSE_RESULT_TOPIC, PATH_TOPIC,
                         RESULT_TOPIC, TASK_TOPIC, ended_mission, error_result, parsed_task,
                         path_cells, plan_result, result_to_json, superseded)
from .planner import (DEFAULT_CYCLE_WEIGHT, DEFAULT_DEADLINE_S, DEFAULT_MAX_EXPANSIONS, Plan,
                      PlanningError, as_formula, check_size, plan, prepare)

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time

NODE_NAME = "planner"  # its name standalone and in bringup.py (--only, params-file section)
TICK_S = 0.05
PARSE_RESULT_MEMORY_S = 5.0  # a parser result whose task never came (lost) is then forgotten
MAX_TASK_CHARS = 20_000  # far beyond the largest plannable formula of the longest landmark names


@dataclass
class _Task:
    postfix: str
    received: float  # node clock, seconds
    id: str | None = None


def path_message(env: Environment, cells: list[int], stamp: Time) -> Path:
    """One pose per cell centre, ENU metres in frame "map", all with the given stamp."""
    path = Path()
    path.header.frame_id, path.header.stamp = MAP_FRAME, stamp
    for cell in cells:
        pose = PoseStamped()
        pose.header = path.header
        pose.pose.position.x, pose.pose.position.y = map(float, env.graph.nodes[cell]["enu"])
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
    return path


class Planner(Node):
    """Queues tasks, learns their ids from the parser, plans them on the map, publishes."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.declare_parameter("map_timeout", 30.0, parameter(
            "seconds a task waits for the first /map/graph before it gets an error result",
            floats=(0.0, 3600.0)))
        self.declare_parameter("id_wait", 0.3, parameter(
            "seconds a task waits for the parser's /ltl/result that names its instruction id",
            floats=(0.0, 10.0)))
        self.declare_parameter("max_expansions", DEFAULT_MAX_EXPANSIONS, parameter(
            "search budget: product states expanded before a task is given up",
            ints=(1, 100_000_000)))
        self.declare_parameter("deadline", DEFAULT_DEADLINE_S, parameter(
            "search budget: seconds a search may take; then the best lasso found, or a "
            "'search budget exhausted' error result", floats=(0.01, 600.0)))
        self.declare_parameter("cycle_weight", DEFAULT_CYCLE_WEIGHT, parameter(
            "a lasso's cost is prefix + cycle_weight x one lap (metres): how much a short patrol "
            "lap counts against a short way to it", floats=(0.0, 1e6)))
        self.declare_parameter("max_queued", BURST_DEPTH, parameter(
            "tasks waiting (for their id, the map or a search) at most; one more is answered "
            "at once with a 'busy' error result", ints=(1, 100_000)))
        self.map_timeout = float(self.get_parameter("map_timeout").value)
        self.id_wait = float(self.get_parameter("id_wait").value)
        self.max_expansions = int(self.get_parameter("max_expansions").value)
        self.deadline = float(self.get_parameter("deadline").value)
        self.cycle_weight = float(self.get_parameter("cycle_weight").value)
        self.max_queued = int(self.get_parameter("max_queued").value)

        self.env: Environment | None = None
        self.fix: tuple[float, float] | None = None
        self.tasks: deque[_Task] = deque()
        self.parsed: deque[tuple[str, str, float]] = deque()  # (postfix, id, received)
        self.flying: dict | None = None  # result of the last published plan
        self.flying_lock = threading.Lock()  # the worker publishes plans, the executor ends them
        self.own_ids = 0

        self.result_pub = self.create_publisher(String, RESULT_TOPIC, BURST_DEPTH)
        self.path_pub = self.create_publisher(Path, PATH_TOPIC, 10)
        self.worker: BoundedWorker[_Task] = BoundedWorker(
            self, "plan", self._answer, self._internal_error, self.max_queued)
        for msg_type, topic, callback, qos in (
                (String, TASK_TOPIC, self._on_task, BURST_DEPTH),
                (String, PARSE_RESULT_TOPIC, self._on_parse_result, BURST_DEPTH),
                (String, GRAPH_TOPIC, self._on_map, LATCHED_QOS),
                (NavSatFix, FIX_TOPIC, self._on_fix, qos_profile_sensor_data),
                (String, MISSION_STATUS_TOPIC, self._on_mission, BURST_DEPTH)):
            self.create_subscription(msg_type, topic, guarded(self, topic, callback), qos)
        self.create_timer(TICK_S, guarded(self, "task queue", self._work))
        self.discovered_by = time.monotonic() + DISCOVERY_GRACE
        self.get_logger().info(f"planning tasks from {TASK_TOPIC} on {GRAPH_TOPIC}; results on "
                               f"{RESULT_TOPIC}, paths on {PATH_TOPIC}")

    # ------------------------------------------------------------------ input
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_task(self, msg: String) -> None:
        task = _Task(msg.data.strip(), self._now())
        if len(self.tasks) >= self.max_queued:
            self._assign_id(task, math.inf)  # its parser result, if in, else its own id
            self._refuse(task, f"busy: {len(self.tasks)} tasks are waiting; this one was not "
                         "planned, send it again later")
            return
        self.tasks.append(task)
        self._work()

    def _on_parse_result(self, msg: String) -> None:
        """Remember (postfix -> id) of each parse; error results have no task to follow."""
        try:
            task_id, postfix = parsed_task(msg.data)
        except ValueError as err:
            self.get_logger().warning(f"ignoring a bad {PARSE_RESULT_TOPIC}: {err}")
            return
        if postfix is not None:
            self.parsed.append((postfix.strip(), task_id, self._now()))
            self._work()

    def _on_map(self, msg: String) -> None:
        try:
            env = environment_from_json(msg.data)
        except MapError as err:
            self.get_logger().error(f"ignoring a bad {GRAPH_TOPIC}: {err}")
            return
        try:
            prepare(env.graph)
        except PlanningError as err:
            self.get_logger().error(f"ignoring a bad {GRAPH_TOPIC}: {err}")
            return
        self.env = env
        self.get_logger().info(f"map {env.name!r}: {len(env.graph)} cells, "
                               f"{len(env.landmarks)} landmarks")
        self._work()

    def _on_fix(self, msg: NavSatFix) -> None:
        # An impossible fix is dropped: kept, it would be every later task's start.
        if msg.status.status != NavSatStatus.STATUS_NO_FIX and is_latlon(msg.latitude,
                                                                         msg.longitude):
            self.fix = (msg.latitude, msg.longitude)

    def _on_mission(self, msg: String) -> None:
        """A plan whose mission ended is no longer being flown: nothing left to supersede."""
        try:
            ended = ended_mission(msg.data)
        except ValueError as err:
            self.get_logger().warning(f"ignoring a bad {MISSION_STATUS_TOPIC}: {err}")
            return
        with self.flying_lock:
            if self.flying is not None and ended == self.flying["id"]:
                self.flying = None

    # ------------------------------------------------------------------ work
    def _work(self) -> None:
        """Answer queued tasks in arrival order, as soon as each has its id and a map."""
        now = self._now()
        while self.parsed and now - self.parsed[0][2] > PARSE_RESULT_MEMORY_S:
            self.parsed.popleft()
        while self.tasks:
            task = self.tasks[0]
            if task.id is None and not self._assign_id(task, now):
                return  # its parser result may still be on the way
            if self.env is None and now - task.received < self.map_timeout:
                return
            self.tasks.popleft()
            if not self.worker.submit(task):
                self._refuse(task, f"busy: {self.worker.capacity} tasks are waiting to be "
                             "planned; this one was not planned, send it again later")

    def _assign_id(self, task: _Task, now: float) -> bool:
        match = next((entry for entry in self.parsed if entry[0] == task.postfix), None)
        if match is not None:
            self.parsed.remove(match)
            task.id = match[1]
        elif now - task.received >= self.id_wait:
            task.id = self._own_id()
        return task.id is not None

    def _own_id(self) -> str:
        self.own_ids += 1
        return f"task-{self.own_ids}"

    def _answer(self, task: _Task) -> None:
        """Plan one task and publish its result (on the worker thread)."""
        env = self.env  # one map for the whole task, even if a new one comes meanwhile
        if env is None:
            self._refuse(task, f"no map on {GRAPH_TOPIC} within map_timeout="
                         f"{self.map_timeout:g} s")
            return
        if len(task.postfix) > MAX_TASK_CHARS:
            self._refuse(task, f"task too long: {len(task.postfix):,} characters (at most "
                         f"{MAX_TASK_CHARS:,})")
            return
        stamp = self.get_clock().now().to_msg()
        start = env.cell_at(*self.fix) if self.fix else env.home_cell
        try:
            found = plan(env.graph, task.postfix, start, max_expansions=self.max_expansions,
                         deadline=self.deadline, cycle_weight=self.cycle_weight)
        except PlanningError as err:
            formula = _checked(task.postfix)
            self._publish(error_result(
                task.id, task.postfix, str(err), (stamp.sec, stamp.nanosec), start=start,
                infix=None if formula is None else ltl.to_infix(formula),
                semantics=None if formula is None else ltl.semantics(formula)))
            return
        self._publish_plan(env, task, found, start, stamp)

    def _publish_plan(self, env: Environment, task: _Task, found: Plan, start: int,
                      stamp) -> None:
        wait_for_subscribers(self.path_pub, self.discovered_by)  # the bridge, at start-up
        result = plan_result(task.id, task.postfix, found, start, (stamp.sec, stamp.nanosec))
        with self.flying_lock:
            replaced, self.flying = self.flying, result
        if replaced is not None:
            self.result_pub.publish(String(data=result_to_json(superseded(replaced))))
            self.get_logger().info(f"{replaced['id']}: superseded by {task.id}")
        self._publish(result)
        self.path_pub.publish(path_message(env, path_cells(result), stamp))

    def _refuse(self, task: _Task, message: str) -> None:
        """An error result for a task that gets no search (busy, no map, too long)."""
        stamp = self.get_clock().now().to_msg()
        self._publish(error_result(task.id, task.postfix[:MAX_TASK_CHARS], message,
                                   (stamp.sec, stamp.nanosec)))

    def _internal_error(self, task: _Task, err: Exception) -> None:
        self._refuse(task, f"internal planner error: {one_line(err)}")

    def _publish(self, result: dict) -> None:
        self.result_pub.publish(String(data=result_to_json(result)))
        if result["error"]:
            self.get_logger().warning(f"{result['id']}: {result['error']:.300}")
        else:
            lap = (f", then laps of {' -> '.join(result['cycle_landmarks']) or 'its cycle'} "
                   f"({result['cycle_cost']:.0f} m each)" if result["cycle"] else "")
            self.get_logger().info(f"{result['id']}: {' -> '.join(result['landmarks'])} "
                                   f"({result['cost']:.0f} m, {len(result['cells'])} cells){lap}")

    def destroy_node(self) -> None:
        self.worker.stop()
        super().destroy_node()


def _checked(postfix: str) -> ltl.Formula | None:
    """The formula of a well-formed postfix of plannable size, else None."""
    try:
        formula = as_formula(postfix)
        check_size(formula)
    except PlanningError:
        return None
    return formula


def main() -> None:
    run_node(Planner, NODE_NAME)


if __name__ == "__main__":
    main()
