"""`bridge`: plans from ROS to a MAVLink vehicle, vehicle state back to ROS.

/plan/path (+ the /plan/result with the same stamp, + the latched /map/graph origin) becomes a
mission that is uploaded, verified and flown; a newer plan replaces the running one (GUIDED
hold, re-upload, set current past the take-off, AUTO). All MAVLink I/O runs in one background
thread (the MissionRunner), so the ROS executor never blocks; the ROS side only reads its
snapshots.
Link loss, refused commands and failed uploads are published, never raised: the runner
reconnects by itself.
"""
from __future__ import annotations

import collections
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus
from std_msgs.msg import String
from std_srvs.srv import Trigger

from drone_bridge import interfaces
from drone_bridge.autopilot import ARDUPILOT
from drone_bridge.fly_action import MAX_GOALS, FlyInstructionServer
from drone_bridge.fence import (FenceError, avoided_landmarks, check_mission_clear,
                                check_vehicle_fences, fence_items, fence_zones)
from drone_bridge.interfaces import ACTIVE_STATES, FINAL_STATES
from drone_bridge.mission import (END_ACTIONS, FOREVER, Loop, Mission, MissionFormatError,
                                  MissionItem, mission_from_path, save_plan)
from drone_bridge.mission_protocol import MissionError, Timing
from drone_bridge.vehicle import (CommandRefused, Interrupted, LinkLost, MissionStopped,
                                  SigningRejected, Telemetry, Vehicle, VehicleError,
                                  VehicleRebooted, mavlink, read_signing_key)
from osm_map_server.environment import MAX_EXTENT_M, Environment, MapError
from osm_map_server.interfaces import (GRAPH_TOPIC, LATCHED_QOS, MAP_FRAME, PayloadError,
                                       environment_from_json)
from osm_map_server.ros_node import BURST_DEPTH, guarded, one_line, parameter, run_node

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time

NODE_NAME = "bridge"  # its name standalone and in bringup.py (--only, params-file section)
LANDMARK_MATCH_M = 1.0  # a path pose this close to a landmark (or its cell centre) is that landmark
MAX_WAITING_PATHS = 100  # paths held for their result or the map; older ones are superseded anyway


@dataclass
class Job:
    """One plan to fly, with the fence its avoid clauses put on the vehicle."""

    mission_id: str
    mission: Mission
    plan_file: str | None
    fence: list[MissionItem] = field(default_factory=list)


@dataclass
class Request:
    """A command from a ROS service for the MAVLink thread; `done` is set with the outcome."""

    action: str  # one of ACTIONS
    done: threading.Event = field(default_factory=threading.Event)
    success: bool = False
    message: str = ""


ACTIONS = ("hold", "land", "return_home")


class MissionRunner(threading.Thread):
    """The MAVLink side: keeps the link up, flies the newest submitted job, tracks progress,
    carries out abort / return-home requests, and keeps the job's fence on the vehicle while
    it flies (cleared after).

    Thread-safe surface: submit(), request(), report(), snapshot(), link_snapshot(), stop()."""

    def __init__(self, vehicle: Vehicle, *, connect_timeout: float, attempts: int,
                 speed: float, arm_timeout: float, takeoff_timeout: float,
                 log: Callable[[str], None]):
        super().__init__(daemon=True, name="mavlink")
        self.vehicle = vehicle
        self.connect_timeout = connect_timeout
        self.attempts = attempts
        self.speed = speed
        self.arm_timeout = arm_timeout
        self.takeoff_timeout = takeoff_timeout
        self.log = log
        self._lock = threading.Lock()
        self._pending: Job | None = None
        self._job: Job | None = None
        self._state = "idle"
        self._error: str | None = None
        self._link = "connecting"
        self._link_error: str | None = None
        self._stopping = threading.Event()
        self._one_off: collections.deque[dict] = collections.deque(maxlen=20)
        self._requests: collections.deque[Request] = collections.deque()
        self._fence_on_vehicle = False

    # ---- called from the ROS thread ----
    def submit(self, job: Job) -> None:
        """Fly this job next; a job not yet started is dropped in its favour."""
        with self._lock:
            self._pending = job

    def request(self, action: str, timeout: float) -> tuple[bool, str]:
        """Carry out `action` (hold, land, return_home) now, interrupting any mission start;
        (success, message) once done, or a failure after `timeout` seconds."""
        req = Request(action)
        with self._lock:
            self._requests.append(req)
            self.vehicle.interrupt(f"{action.replace('_', ' ')} requested")
        if not req.done.wait(timeout):
            return False, f"{action}: no outcome within {timeout:g} s (link: {self._link})"
        return req.success, req.message

    def report(self, mission_id: str, state: str, error: str | None = None) -> None:
        """Report a plan that is not flown (bad path: "failed"; no map yet: "waiting_for_map")
        without touching the vehicle; while a mission is active it stays the current status
        and this one is published once on its own."""
        job = Job(mission_id, Mission([], (0.0, 0.0, 0.0)), None)
        with self._lock:
            if self._job is None or self._state in FINAL_STATES + ("idle",):
                self._job, self._state, self._error = job, state, error
            elif self._job.mission_id != mission_id:
                self._one_off.append(self._status(job, state, error))

    def drain_one_off(self) -> list[dict]:
        """Statuses to publish once: replaced missions, plans refused while another flies."""
        with self._lock:
            items, self._one_off = list(self._one_off), collections.deque(maxlen=20)
        return items

    def stop(self) -> None:
        self._stopping.set()
        self.vehicle.interrupt("the bridge is shutting down")

    def snapshot(self) -> dict[str, Any]:
        """The /mission/status payload now (a plan held back by a missing link shows as
        "waiting_for_link" unless a mission is active)."""
        with self._lock:
            job, state, error = self._job, self._state, self._error
            if (self._pending is not None and self._link != "connected"
                    and state not in ACTIVE_STATES):
                job, state, error = self._pending, "waiting_for_link", None
        return self._status(job, state, error)

    def _status(self, job: Job | None, state: str, error: str | None) -> dict[str, Any]:
        telemetry = self.vehicle.telemetry
        flying = state in ("flying", "link_lost", "done", "aborted") and job is not None
        reached = list(telemetry.reached) if flying else []
        mission = job.mission if job else None
        loop = mission.loop if mission else None
        return {
            "id": job.mission_id if job else None, "state": state,
            "current_item": telemetry.mission_current if flying else None,
            "items_reached": reached, "total": len(mission.items) if mission else 0,
            "waypoints": mission.waypoint_count if mission else 0,
            "landmarks_reached": [mission.landmarks[s] for s in reached
                                  if mission and s in mission.landmarks],
            "lap": _lap(loop, telemetry.laps_done, reached, state) if loop and flying else (
                0 if loop else None),
            "laps": loop.laps if loop else None,
            "done": state == "done", "error": error,
            "plan_file": job.plan_file if job else None,
            "fence_items": len(job.fence) if job else 0,
        }

    def link_snapshot(self) -> tuple[str, str | None]:
        with self._lock:
            return self._link, self._link_error

    # ---- the MAVLink thread ----
    def _set(self, **fields: Any) -> None:
        with self._lock:
            for key, value in fields.items():
                setattr(self, f"_{key}", value)

    def run(self) -> None:
        while not self._stopping.is_set():
            try:
                self._step()
            except Exception as exc:  # noqa: BLE001 - the thread must outlive any failure
                self.log(f"MAVLink loop error: {type(exc).__name__}: {exc}")
                self._set(link_error=f"{type(exc).__name__}: {exc}")
                time.sleep(0.5)
        self.vehicle.close()

    def _step(self) -> None:
        vehicle = self.vehicle
        if not vehicle.link_up:
            self._reconnect()
            return
        if self._serve_request():
            return
        with self._lock:
            job, self._pending = self._pending, None
        if job is not None:
            self._start(job)
            return
        vehicle.pump(0.1)
        with self._lock:
            job, state = self._job, self._state
        if job is None or state not in ("flying", "link_lost"):
            return
        try:
            done = vehicle.mission_done(job.mission)
        except (MissionStopped, VehicleRebooted) as exc:  # landed, rebooted, disarmed by others
            self.log(f"mission {job.mission_id}: {exc}")
            self._end(job, "failed", str(exc))
            return
        if done:
            self.log(f"mission {job.mission_id} done")
            self._end(job, "done", None)
        elif state == "link_lost":
            self.log(f"mission {job.mission_id}: link back, still flying")
            self._set(state="flying", error=None)

    def _end(self, job: Job, state: str, error: str | None) -> None:
        """A mission is over: record it, then take its fence off the vehicle."""
        with self._lock:
            if self._job is job:
                self._state, self._error = state, error
        self._clear_fence()

    def _reconnect(self) -> None:
        """(Re)open the link: "connecting" until the first heartbeat ever, "lost" after. A
        mission in flight shows "link_lost" meanwhile; its fate is known once the link is
        back (still flying, landed, or lost to a vehicle restart)."""
        vehicle = self.vehicle
        state = "lost" if vehicle.connections else "connecting"
        if self.link_snapshot()[0] == "connected":
            why = f"no heartbeat for {vehicle.heartbeat_timeout:g} s"
            self.log(f"link lost ({why}); reconnecting")
            with self._lock:
                self._link, self._link_error = state, why
                if self._state == "flying":
                    self._state = "link_lost"
                    self._error = (f"link lost at item {vehicle.telemetry.mission_current}: "
                                   f"{why}; waiting for the vehicle")
        try:
            vehicle.connect(self.connect_timeout)
            self._set(link="connected", link_error=None)
        except LinkLost as exc:
            vehicle.close()
            self._set(link=state, link_error=str(exc))
        self._fail_requests_while_down()

    def _fail_requests_while_down(self) -> None:
        if self.vehicle.link_up:
            return
        with self._lock:
            requests, self._requests = list(self._requests), collections.deque()
        for req in requests:
            req.message = f"{req.action}: the link to the vehicle is down ({self._link_error})"
            req.done.set()

    def _serve_request(self) -> bool:
        """Carry out one abort / return-home request, if any; the mission ends "aborted"."""
        with self._lock:
            if not self._requests:
                return False
            req = self._requests.popleft()
            self.vehicle.interrupt(None)
            self._pending = None  # an abort also drops a plan not started yet
            job, state = self._job, self._state
        actions = {"hold": self.vehicle.hold, "land": self.vehicle.land,
                   "return_home": self.vehicle.return_home}
        try:
            actions[req.action]()
            mode = self.vehicle.telemetry.mode
            req.success, req.message = True, f"{req.action}: vehicle in {mode}"
            if job is not None and state in ACTIVE_STATES:
                self._end(job, "aborted", f"{req.action} requested: vehicle in {mode}")
        except (MissionError, VehicleError) as exc:
            req.message = f"{req.action} failed: {exc}"
        self.log(req.message)
        req.done.set()
        return True

    def _start(self, job: Job) -> None:
        with self._lock:
            if (self._job not in (None, job)
                    and self._state in ACTIVE_STATES):
                self._one_off.append(self._status(self._job, "replaced", None))
            job.mission = job.mission.for_autopilot(self.vehicle.autopilot.home_is_item_0)
            self._job, self._state, self._error = job, "uploading", None
        self.log(f"mission {job.mission_id}: {len(job.mission.items)} items, "
                 f"{len(job.fence)} fence items")
        try:
            self.vehicle.fly(job.mission, speed=self.speed or None, attempts=self.attempts,
                             arm_timeout=self.arm_timeout, takeoff_timeout=self.takeoff_timeout,
                             on_stage=lambda stage: self._set(state=stage),
                             before_start=lambda: self._put_fence(job))
            self._set(state="flying")
        except Interrupted:
            return  # an abort request took over; it says what happened to this job
        except FenceError as exc:  # found before arming: nothing to undo on the vehicle
            self.log(f"mission {job.mission_id}: fence: {exc}")
            self._end(job, "failed", f"fence: {exc}")
        except (MissionError, VehicleError) as exc:
            if isinstance(exc, LinkLost) and not isinstance(exc, SigningRejected) \
                    or not self.vehicle.link_up:
                with self._lock:  # fly it once the link is back, unless a newer plan came
                    self._pending = self._pending or job
                    self._state = "waiting_for_link"
                    self._link_error = f"link lost while starting {job.mission_id}: {exc}"
                return
            kind = ("upload failed" if isinstance(exc, MissionError) else
                    "vehicle refused" if isinstance(exc, CommandRefused) else
                    "vehicle restarted" if isinstance(exc, VehicleRebooted) else "start failed")
            self.log(f"mission {job.mission_id}: {kind}: {exc}")
            self._end(job, "failed", f"{kind}: {exc}")

    def _put_fence(self, job: Job) -> None:
        """The job's fence on the vehicle and enabled (MAV_CMD_DO_FENCE_ENABLE); a job without
        one clears the fence an earlier job left."""
        if not job.fence:
            self._clear_fence()
            return
        vehicle = self.vehicle
        ardupilot = vehicle.autopilot is ARDUPILOT
        if ardupilot:  # enabling also switches on its circle and altitude fences
            home = vehicle.telemetry.home or job.mission.home
            check_vehicle_fences(job.mission, home[:2], int(vehicle.read_param("FENCE_TYPE")),
                                 vehicle.read_param("FENCE_RADIUS"),
                                 vehicle.read_param("FENCE_ALT_MAX"))
        vehicle.fence.upload_verified(job.fence, attempts=self.attempts)
        self._fence_on_vehicle = True
        if ardupilot:  # PX4 enforces an uploaded geofence by itself (GF_ACTION)
            vehicle.command_ok(mavlink.MAV_CMD_DO_FENCE_ENABLE, 1)

    def _clear_fence(self) -> None:
        """Disable and clear the fence a mission put on the vehicle (logged when it fails: the
        vehicle keeps enforcing it, which is the safe side)."""
        if not self._fence_on_vehicle or self.vehicle.fence is None:
            return
        try:
            if self.vehicle.autopilot is ARDUPILOT:
                self.vehicle.command_ok(mavlink.MAV_CMD_DO_FENCE_ENABLE, 0)
            self.vehicle.fence.clear()
            self._fence_on_vehicle = False
            self.log("fence disabled and cleared")
        except (MissionError, VehicleError) as exc:
            self.log(f"fence not cleared: {exc}")


def _lap(loop: Loop, laps_done: int, reached: list[int], state: str) -> int:
    """The lap being flown: 0 before the lap's first waypoint, then laps done + 1, at most
    the laps planned."""
    if loop.first not in reached and not laps_done:
        return 0
    return laps_done if loop.laps != FOREVER and laps_done >= loop.laps else laps_done + 1


def landmark_poses(points: list[tuple[float, float]], env: Environment) -> dict[int, str]:
    """Which path points are landmarks: within LANDMARK_MATCH_M of a landmark's position or of
    its cell's centre (the planner's poses are cell centres)."""
    spots = []
    for landmark in env.landmarks:
        spots.append((env.graph.nodes[landmark.cell]["enu"], landmark.name))
        spots.append((env.frame.to_enu(landmark.lat, landmark.lon)[:2], landmark.name))
    found = {}
    for i, (e, n) in enumerate(points):
        for (le, ln), name in spots:
            if math.hypot(e - le, n - ln) <= LANDMARK_MATCH_M:
                found[i] = name
                break
    return found


PARAMETERS: dict[str, tuple[Any, ParameterDescriptor]] = {
    # Connection and timing parameters are read once at start-up, hence read-only; the
    # mission-shaping ones (read_only=False) apply to the next plan.
    "mavlink_address": ("udpout:127.0.0.1:14550", parameter(
        "pymavlink address of the vehicle (udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, "
        "or a serial device such as /dev/ttyACM0 or /dev/ttyUSB0,57600)")),
    "altitude": (30.0, parameter("flight altitude above home, m", floats=(1.0, 500.0),
                                 read_only=False)),
    "speed": (5.0, parameter("cruise speed, m/s (0 = the vehicle's default)", floats=(0.0, 50.0))),
    "end_action": ("land", parameter("how the mission ends: land | rtl", read_only=False)),
    "patrol_laps": (3, parameter(
        "laps a patrol (a plan with a cycle) flies, by DO_JUMP back to the lap's start; -1 = "
        "until aborted or a failsafe", ints=(-1, 100_000), read_only=False)),
    "thin_tolerance": (1.0, parameter(
        "drop path points closer than this to the straight line through their neighbours "
        "(landmarks always stay), m", floats=(0.0, 100.0), read_only=False)),
    "message_timeout": (1.5, parameter("mission protocol per-message timeout, s",
                                       floats=(0.05, 30.0))),
    "item_timeout": (0.25, parameter("mission protocol per-item timeout, s", floats=(0.01, 10.0))),
    "retries": (5, parameter("mission protocol resends before giving up", ints=(0, 50))),
    "upload_attempts": (3, parameter("whole-upload attempts (e.g. after a reboot)", ints=(1, 20))),
    "heartbeat_timeout": (3.0, parameter("silence that counts as a lost link, s",
                                         floats=(0.5, 60.0))),
    "connect_timeout": (5.0, parameter("wait per (re)connection attempt, s", floats=(0.5, 120.0))),
    "arm_timeout": (30.0, parameter("wait for position and arming, s", floats=(1.0, 600.0))),
    "takeoff_timeout": (60.0, parameter("wait for the take-off altitude, s", floats=(1.0, 600.0))),
    "result_wait": (1.0, parameter(
        "how long a /plan/path waits for its /plan/result (for the id), s", floats=(0.0, 30.0),
        read_only=False)),
    "plan_file": ("", parameter(
        "export every mission as a QGroundControl .plan file here ('' = no export)",
        read_only=False)),
    "signing_key_file": ("", parameter(
        "file holding the MAVLink 2 signing key (64 hex digits, or 32 raw bytes); '' = "
        "unsigned. The key itself is never a parameter")),
    "fences": (True, parameter(
        "put the task's avoid clauses on the vehicle as exclusion fences", read_only=False)),
    "fence_margin": (5.0, parameter("exclusion fence margin around an avoided cell, m",
                                    floats=(0.0, 500.0), read_only=False)),
    "inclusion_fence": (False, parameter(
        "also fence the vehicle inside the map region (with any avoid clause)",
        read_only=False)),
    "abort_action": ("hold", parameter("what /drone/abort does: hold | land", read_only=False)),
    "service_timeout": (15.0, parameter("wait for the vehicle in /drone/abort and "
                                        "/drone/return_home, s", floats=(1.0, 120.0),
                                        read_only=False)),
    "instruction_timeout": (120.0, parameter(
        "FlyInstruction: wait for the parser's and the planner's answers and for the flight "
        "to begin, s", floats=(1.0, 3600.0), read_only=False)),
}
ABORT_ACTIONS = ("hold", "land")


class BridgeNode(Node):
    """Subscribes plans and the map; publishes fix, pose and status; serves abort,
    return-home and the FlyInstruction action; delegates MAVLink to the MissionRunner."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        for name, (default, descriptor) in PARAMETERS.items():
            self.declare_parameter(name, default, descriptor)
        self.add_on_set_parameters_callback(self._check_parameters)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        checked = self._check_parameters_dict(p)
        if checked:
            raise SystemExit(f"bridge: {checked}")
        try:
            key = read_signing_key(p["signing_key_file"])
        except ValueError as exc:
            raise SystemExit(f"bridge: parameter signing_key_file: {exc}") from None
        vehicle = Vehicle(p["mavlink_address"], heartbeat_timeout=p["heartbeat_timeout"],
                          timing=Timing(p["message_timeout"], p["item_timeout"], p["retries"]),
                          signing_key=key, log=self.get_logger().info)
        self.runner = MissionRunner(vehicle, connect_timeout=p["connect_timeout"],
                                    attempts=p["upload_attempts"], speed=p["speed"],
                                    arm_timeout=p["arm_timeout"],
                                    takeoff_timeout=p["takeoff_timeout"],
                                    log=self.get_logger().info)
        self.env: Environment | None = None
        self._results: collections.OrderedDict[tuple[int, int], dict] = collections.OrderedDict()
        self._paths: list[tuple[float, PathMsg]] = []  # (received, path) awaiting result or map
        self._last_status: str | None = None
        self._last_status_time = 0.0
        self.fix_pub = self.create_publisher(NavSatFix, interfaces.FIX_TOPIC, 10)
        self.pose_pub = self.create_publisher(PoseStamped, interfaces.POSE_TOPIC, 10)
        self.drone_pub = self.create_publisher(String, interfaces.DRONE_STATUS_TOPIC, 10)
        self.mission_pub = self.create_publisher(String, interfaces.MISSION_STATUS_TOPIC,
                                                 BURST_DEPTH)
        self._fly_guarded = guarded(self, interfaces.PATH_TOPIC, self._fly, self._fly_failed)
        for msg_type, topic, callback, qos in (
                (String, GRAPH_TOPIC, self._on_map, LATCHED_QOS),
                (PathMsg, interfaces.PATH_TOPIC, self._on_path, 10),
                (String, interfaces.PLAN_RESULT_TOPIC, self._on_result, BURST_DEPTH)):
            self.create_subscription(msg_type, topic, guarded(self, topic, callback), qos)
        # The services wait for the MAVLink thread: their own callback group and a
        # multi-threaded executor (main()) keep status publishing going meanwhile.
        services = MutuallyExclusiveCallbackGroup()
        self.create_service(Trigger, interfaces.ABORT_SERVICE, self._on_abort,
                            callback_group=services)
        self.create_service(Trigger, interfaces.RETURN_HOME_SERVICE, self._on_return_home,
                            callback_group=services)
        self.fly_server = FlyInstructionServer(
            self, lambda action: self.runner.request(
                action, self.get_parameter("service_timeout").value),
            lambda name: self.get_parameter(name).value)
        for period, callback in ((0.1, self._publish_mission_status),
                                 (0.2, self._publish_vehicle), (0.1, self._dispatch_paths)):
            self.create_timer(period, guarded(self, callback.__name__.strip("_"), callback))
        self.runner.start()

    # ---- parameters ----
    def _check_parameters_dict(self, p: dict[str, Any]) -> str | None:
        if p.get("end_action", "land") not in END_ACTIONS:
            return f"end_action must be one of {sorted(END_ACTIONS)}, got {p['end_action']!r}"
        if p.get("patrol_laps", 1) == 0:
            return "patrol_laps must be -1 (until aborted) or at least 1, got 0"
        if p.get("abort_action", "hold") not in ABORT_ACTIONS:
            return f"abort_action must be one of {ABORT_ACTIONS}, got {p['abort_action']!r}"
        return None

    def _check_parameters(self, params) -> SetParametersResult:
        problem = self._check_parameters_dict({p.name: p.value for p in params})
        return SetParametersResult(successful=problem is None, reason=problem or "")

    # ---- services ----
    def _on_abort(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        return self._serve(self.get_parameter("abort_action").value, response)

    def _on_return_home(self, request: Trigger.Request, response: Trigger.Response
                        ) -> Trigger.Response:
        return self._serve("return_home", response)

    def _serve(self, action: str, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.runner.request(
            action, self.get_parameter("service_timeout").value)
        self.get_logger().info(f"service: {response.message}")
        return response

    # ---- inputs ----
    def _on_map(self, msg: String) -> None:
        try:
            self.env = environment_from_json(msg.data)
            self.get_logger().info(f"map {self.env.name}: origin {self.env.origin}")
        except (MapError, PayloadError, ValueError) as exc:
            self.get_logger().error(f"ignoring /map/graph: {exc}")

    def _on_result(self, msg: String) -> None:
        try:
            payload, stamp = interfaces.parse_plan_result(msg.data)
        except ValueError as exc:
            self.get_logger().error(f"ignoring /plan/result: {exc}")
            return
        self._results[stamp] = payload
        self.fly_server.on_plan_result(payload)
        while len(self._results) > 100:
            self._results.popitem(last=False)

    def _on_path(self, msg: PathMsg) -> None:
        self._paths = self._paths[-(MAX_WAITING_PATHS - 1):] + [(time.monotonic(), msg)]

    def _dispatch_paths(self) -> None:
        """Fly the newest path whose result arrived (or waited long enough), once a map is in."""
        wait = self.get_parameter("result_wait").value
        ready = [p for p in self._paths
                 if self._stamp(p[1]) in self._results or time.monotonic() - p[0] >= wait]
        if not ready:
            return
        if self.env is None:
            self.runner.report(self._mission_id(ready[-1][1]), "waiting_for_map")
            return
        newest = ready[-1]  # it supersedes every path received before it
        self._paths = self._paths[next(i for i, p in enumerate(self._paths) if p is newest) + 1:]
        self._fly_guarded(newest[1])

    @staticmethod
    def _stamp(msg: PathMsg) -> tuple[int, int]:
        return msg.header.stamp.sec, msg.header.stamp.nanosec

    def _mission_id(self, msg: PathMsg) -> str:
        result = self._results.get(self._stamp(msg))
        sec, nanosec = self._stamp(msg)
        return result["id"] if result else f"path-{sec}.{nanosec:09d}"

    def _fly(self, msg: PathMsg) -> None:
        """Build the mission (and the fence of its avoid clauses) for a path and hand it to
        the runner (or report why not)."""
        mission_id = self._mission_id(msg)
        result = self._results.get(self._stamp(msg))
        if not self.fly_server.take_up(mission_id):
            self.runner.report(mission_id, "aborted", "its FlyInstruction goal was canceled "
                               "before the flight")
            return
        if result and result.get("error"):
            self.runner.report(mission_id, "failed", f"planner error: {result['error']}")
            return
        if msg.header.frame_id not in ("", MAP_FRAME):
            self.runner.report(mission_id, "failed", f"/plan/path frame is "
                               f"{msg.header.frame_id!r}, expected {MAP_FRAME!r}")
            return
        points = [(p.pose.position.x, p.pose.position.y) for p in msg.poses]
        if not points:
            self.runner.report(mission_id, "failed", "/plan/path has no poses")
            return
        outside = next((i for i, point in enumerate(points)
                        if not all(abs(v) <= MAX_EXTENT_M for v in point)), None)  # NaN too
        if outside is not None:
            self.runner.report(mission_id, "failed", f"/plan/path pose {outside} at "
                               f"{points[outside]} m is not on a map (at most "
                               f"{MAX_EXTENT_M:g} m from its origin)")
            return
        home = self.runner.vehicle.telemetry.home
        try:
            lap = self._lap(result, len(points))
            mission = mission_from_path(
                points, self.env.frame, self.get_parameter("altitude").value,
                self.get_parameter("end_action").value,
                landmarks=landmark_poses(points, self.env),
                thin_tolerance=self.get_parameter("thin_tolerance").value, home=home, lap=lap)
            zones = self._fence_zones(result, mission)
        except (MissionFormatError, FenceError, ValueError) as exc:
            self.runner.report(mission_id, "failed", str(exc))
            return
        plan_file = self.get_parameter("plan_file").value or None
        if plan_file:
            try:
                save_plan(mission, Path(plan_file), zones=zones,
                          firmware_type=self.runner.vehicle.autopilot.mav_autopilot)
            except OSError as exc:
                self.get_logger().error(f"cannot export {plan_file}: {exc}")
                plan_file = None
        self.get_logger().info(f"plan {mission_id}: {len(points)} poses -> "
                               f"{mission.waypoint_count} waypoints, {len(zones)} fence zones"
                               + (f", a lap from item {mission.loop.first} to "
                                  f"{mission.loop.end} flown {self._laps_text(mission.loop)}"
                                  if mission.loop else ""))
        self.runner.submit(Job(mission_id, mission, plan_file, fence_items(zones)))

    def _fence_zones(self, result: dict | None, mission: Mission) -> list:
        """The fence zones of the plan's avoid clauses (none without a /plan/result, or with
        fences off); FenceError if the mission itself would enter one."""
        if not (result and self.get_parameter("fences").value):
            return []
        avoided = avoided_landmarks(result["postfix"], self.env)
        if not avoided:
            return []
        zones = fence_zones(self.env, avoided, self.get_parameter("fence_margin").value,
                            inclusion=self.get_parameter("inclusion_fence").value)
        check_mission_clear(mission, zones)
        return zones

    def _lap(self, result: dict | None, poses: int) -> tuple[int, int] | None:
        """(pose index of the lap's first cell, laps) for a plan with a cycle, else None. The
        planner's path is the prefix then one lap back to its first cell (ltl_planner_node's
        interfaces)."""
        if not result or not result["cycle"]:
            return None
        first = len(result["cells"]) - 1
        if poses != first + len(result["cycle"]) + 1:
            raise MissionFormatError(f"/plan/path has {poses} poses, its /plan/result a way in "
                                     f"of {len(result['cells'])} cells and a lap of "
                                     f"{len(result['cycle'])}")
        return first, self.get_parameter("patrol_laps").value

    @staticmethod
    def _laps_text(loop: Loop) -> str:
        return "until stopped" if loop.laps == FOREVER else f"{loop.laps} times"

    def _fly_failed(self, msg: PathMsg, err: Exception) -> None:
        self.runner.report(self._mission_id(msg), "failed",
                           f"internal bridge error: {one_line(err)}")

    # ---- outputs ----
    def _publish_mission_status(self) -> None:
        for status in self.runner.drain_one_off():
            self.mission_pub.publish(String(data=interfaces.mission_status_json(status)))
            self.fly_server.on_mission_status(status)
        status = self.runner.snapshot()
        self.fly_server.on_mission_status(status)
        text = interfaces.mission_status_json(status)
        now = time.monotonic()
        if text != self._last_status or now - self._last_status_time >= 1.0:
            self.mission_pub.publish(String(data=text))
            self._last_status, self._last_status_time = text, now

    def _publish_vehicle(self) -> None:
        """/drone/status always; /drone/fix and /drone/pose while the link is up. During an
        outage the vehicle's mode, arming and ground state are unknown (UNKNOWN, null), not
        the last values heard: `age` says how old the last word from the vehicle is."""
        vehicle = self.runner.vehicle
        t = vehicle.telemetry
        link, error = self.runner.link_snapshot()
        live = link == "connected"
        self.drone_pub.publish(String(data=interfaces.drone_status_json({
            "link": link, "address": vehicle.address, "system_id": vehicle.target_system,
            "autopilot": vehicle.autopilot.name if vehicle.connections else None,
            "mode": t.mode if live else "UNKNOWN", "armed": t.armed if live else None,
            "lat": t.lat, "lon": t.lon, "alt": t.alt_rel,
            "fix_type": t.fix_type, "battery": t.battery_remaining,
            "on_ground": t.on_ground if live else None,
            "age": round(time.monotonic() - t.last_heard, 3) if t.last_heard else None,
            "reconnects": max(0, vehicle.connections - 1), "reboots": vehicle.reboots,
            "error": error})))
        if not (live and t.has_position):
            return
        stamp = self.get_clock().now().to_msg()
        self.fix_pub.publish(nav_sat_fix(t, stamp))
        if self.env is not None:
            pose = PoseStamped()
            pose.header.stamp, pose.header.frame_id = stamp, MAP_FRAME
            east, north, _ = self.env.frame.to_enu(t.lat, t.lon)
            pose.pose.position.x, pose.pose.position.y = east, north
            pose.pose.position.z = t.alt_rel or 0.0
            yaw = math.radians(90.0 - (t.heading or 0.0))  # compass heading -> ENU yaw
            pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            self.pose_pub.publish(pose)

    def destroy_node(self) -> None:
        self.fly_server.destroy()
        self.runner.stop()
        self.runner.join(timeout=3.0)
        super().destroy_node()


def nav_sat_fix(t: Telemetry, stamp: Time) -> NavSatFix:
    """NavSatFix from the vehicle's telemetry: altitude above the WGS 84 ellipsoid when the
    GPS reports it (GPS_RAW_INT alt_ellipsoid), else the vehicle's AMSL altitude; covariance
    from the GPS's accuracy estimates (h_acc / v_acc: DIAGONAL_KNOWN) or its dilution of
    precision (HDOP / VDOP with a 1 m range error, as mavros does: APPROXIMATED)."""
    fix = NavSatFix()
    fix.header.stamp, fix.header.frame_id = stamp, "base_link"
    fix.status.status = (NavSatStatus.STATUS_FIX if t.fix_type >= 2
                         else NavSatStatus.STATUS_NO_FIX)
    fix.status.service = NavSatStatus.SERVICE_GPS
    fix.latitude, fix.longitude = t.lat, t.lon
    fix.altitude = t.alt_ellipsoid if t.alt_ellipsoid is not None else (t.alt_amsl or 0.0)
    if t.h_acc is not None and t.v_acc is not None:
        horizontal, vertical = t.h_acc, t.v_acc
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    elif t.eph is not None and t.epv is not None:
        horizontal, vertical = t.eph, t.epv
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_APPROXIMATED
    else:
        fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
        return fix
    fix.position_covariance = [horizontal ** 2, 0.0, 0.0, 0.0, horizontal ** 2, 0.0,
                               0.0, 0.0, vertical ** 2]
    return fix


def main() -> None:
    # Threads for the timers and subscriptions, the two services and every followed goal.
    run_node(BridgeNode, NODE_NAME,
             executor=lambda: MultiThreadedExecutor(num_threads=MAX_GOALS + 4))
