"""Entry script: bring up the whole node graph, one process per node (ROS launch is not
available here), and optionally fly one instruction to completion.

    .venv/bin/python bringup.py --instruction "Go to the Ateneum, then the National Theatre"
    .venv/bin/python bringup.py --env boston                  # keep serving /instruction
    .venv/bin/python bringup.py --env area.osm --center 30.2849,-97.7341 --radius 400
    .venv/bin/python bringup.py --only sitl,bridge            # the vehicle's computer ...
    .venv/bin/python bringup.py --only map_server,planner,parser   # ... and the ground station
    .venv/bin/python bringup.py --send "Fly to the Ateneum"   # join a running graph, send, wait
    .venv/bin/python bringup.py --autopilot tcp:127.0.0.1:5760   # fly ArduCopter/PX4, no drone-sitl

Every process shares one ROS_DOMAIN_ID (honoured when set, else picked and printed) with
discovery limited to this host. Parameters come from one YAML file per environment
(config/environments/). Each node logs to its own file. Any child dying, or Ctrl-C, shuts every
child down, and the script says which child and why; a bad message on a topic it reads is
logged and ignored, never the end of the graph.
"""
from __future__ import annotations

import argparse
import collections
import ctypes
import json
import os
import random
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import yaml

if TYPE_CHECKING:
    from osm_map_server.environment import Environment

ROOT = Path(__file__).resolve().parent
FASTDDS_PROFILE = ROOT / "config" / "fastdds.xml"
CONFIG_DIR = ROOT / "config" / "environments"
BIN = Path(sys.executable).parent
# Every process of the graph: the name used by --only -> console script. For a ROS node that name
# is also its own node name (each node.py's NODE_NAME) and its section of the parameters file, so
# bringup runs each node exactly as one would by hand and a params file works both ways.
NODES = {"sitl": "drone-sitl", "map_server": "map_server", "planner": "planner",
         "parser": "parser", "bridge": "bridge"}
ROS_NODES = [n for n in NODES if n != "sitl"]
SUPERVISOR_NAME = "bringup"  # the supervisor's own node name; `--send` joins as bringup_send
MISSION_ENDS = ("done", "failed", "replaced", "aborted")  # /mission/status: a flight's end
RESULTS_KEPT = 10_000  # per topic: the newest results a --send or --instruction may look up


def pick_domain_id() -> int:
    """A ROS_DOMAIN_ID of this run's own (1-101), so concurrent runs never see each other."""
    return random.SystemRandom().randint(1, 101)


def ros_environment(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Process environment for one graph: its domain, discovery limited to this host, the
    Fast DDS profile with short announcement periods, and the Fast DDS RMW."""
    env = dict(os.environ if base is None else base)
    env.update({
        "ROS_DOMAIN_ID": str(domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "FASTDDS_DEFAULT_PROFILES_FILE": str(FASTDDS_PROFILE),
        "PYTHONUNBUFFERED": "1",
    })
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    return env


# --------------------------------------------------------------------------- configuration

def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def load_config(env: str, path: Path | None) -> dict[str, Any]:
    """The environment's YAML (config/environments/<env>.yaml, else default.yaml), with the
    environment name or file put into every node that takes one."""
    if path is None:
        named = CONFIG_DIR / f"{Path(env).stem if os.sep in env else env}.yaml"
        path = named if named.exists() else CONFIG_DIR / "default.yaml"
    config = yaml.safe_load(path.read_text()) or {}
    config.setdefault("nodes", {})
    config.setdefault("sitl", {})
    for node in ("map_server", "parser"):
        config["nodes"].setdefault(node, {})["environment"] = env
    config["path"] = str(path)
    return config


def run_environment(spec: str, center: str | None, radius: float | None,
                    run_dir: Path) -> str:
    """The environment every node of this run loads. With a centre or a radius it is `spec`
    (a registry name or a map file) with those, written as a registry entry of this run
    (run_dir/registry.yaml, which every node finds through DRONE_LTL_REGISTRY) and named like
    the file; without, `spec` itself. Raises MapError on a bad centre."""
    from osm_map_server.environment import REGISTRY_ENV_VAR, parse_center, registry

    if not center and radius is None:
        return spec
    known = registry()
    if spec in known:
        name, entry = spec, dict(known[spec])
    else:
        name, entry = Path(spec).name.split(".")[0], {"source": str(Path(spec).expanduser()
                                                                    .resolve())}
    if center:
        entry["center"] = list(parse_center(center))
    if radius is not None:
        entry["radius"] = radius
    path = run_dir / "registry.yaml"
    path.write_text(yaml.safe_dump({name: entry}, sort_keys=True))
    os.environ[REGISTRY_ENV_VAR] = os.pathsep.join(
        p for p in (os.environ.get(REGISTRY_ENV_VAR), str(path)) if p)
    return name


def write_ros_params(config: dict[str, Any], out: Path) -> Path:
    """A ROS 2 parameters file with one section per node of the graph."""
    params = {node: {"ros__parameters": values} for node, values in config["nodes"].items()}
    out.write_text(yaml.safe_dump(params, sort_keys=True))
    return out


def sitl_argv(config: dict[str, Any], address: str, home: tuple[float, float],
              fence_radius: float) -> list[str]:
    """drone-sitl's command line: the config's `sitl` flags (a list repeats its flag), with
    a circle fence (FENCE_RADIUS) wide enough for the whole map, as an operator would set it."""
    argv = [str(BIN / NODES["sitl"]), "--address", address,
            "--home", f"{home[0]:.7f},{home[1]:.7f},0",
            "--param", f"FENCE_RADIUS={min(10_000, fence_radius):.0f}"]
    for key, value in config["sitl"].items():
        for one in value if isinstance(value, list) else [value]:
            argv += [f"--{key.replace('_', '-')}", str(one)]
    return argv


def parse_autopilot(address: str) -> str:
    """An external vehicle's MAVLink address, as pymavlink takes it: tcp:HOST:PORT,
    udpin:HOST:PORT, udpout:HOST:PORT, or a serial device (/dev/ttyACM0, /dev/ttyUSB0,57600,
    COM3)."""
    kind, _, rest = address.partition(":")
    if kind in ("tcp", "udpin", "udpout", "udp"):
        host, _, port = rest.rpartition(":")
        if host and port.isdigit() and 0 < int(port) < 65536:
            return address
    elif address.startswith("/dev/") or address.upper().startswith("COM"):
        return address
    raise argparse.ArgumentTypeError(
        f"bad autopilot address {address!r}: expected tcp:HOST:PORT, udpin:HOST:PORT, "
        "udpout:HOST:PORT or a serial device such as /dev/ttyACM0 or /dev/ttyUSB0,57600")


# --------------------------------------------------------------------------- processes

STOP_TIMEOUT = 10.0
"""Seconds every child gets, all at once, to stop after SIGINT before it is killed."""

_PR_SET_PDEATHSIG = 1  # prctl option (linux/prctl.h)


def _die_with_parent() -> None:
    """In a child before exec: the kernel sends it SIGTERM if bringup itself dies (even by
    SIGKILL), so a killed bringup never leaves nodes running in its domain."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


@dataclass
class Child:
    name: str
    argv: list[str]
    log_path: Path
    popen: subprocess.Popen | None = None

    def start(self, env: dict[str, str]) -> None:
        log = open(self.log_path, "w")
        self.popen = subprocess.Popen(self.argv, stdout=log, stderr=subprocess.STDOUT, env=env,
                                      start_new_session=True, preexec_fn=_die_with_parent)
        log.close()

    def exit_code(self) -> int | None:
        return self.popen.poll() if self.popen else None

    def last_lines(self, n: int = 8) -> str:
        lines = self.log_path.read_text(errors="replace").splitlines() if \
            self.log_path.exists() else []
        return "\n".join("    " + line for line in lines[-n:])

    def signal_group(self, signum: int) -> None:
        """Send a signal to the child's process group, if it still runs."""
        if self.popen is not None and self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, signum)
            except ProcessLookupError:
                pass

    def reap(self, deadline: float) -> None:
        """Wait for the child until the deadline (time.monotonic), then kill it; always reaped."""
        if self.popen is None:
            return
        try:
            self.popen.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.signal_group(signal.SIGKILL)
            self.popen.wait()


@dataclass
class Graph:
    """The children of one bringup, started together and stopped together."""

    children: list[Child] = field(default_factory=list)

    def start(self, env: dict[str, str]) -> None:
        for child in self.children:
            child.start(env)
            print(f"started {child.name} (pid {child.popen.pid})")

    def dead_child(self) -> Child | None:
        return next((c for c in self.children if c.exit_code() is not None), None)

    def stop(self, timeout: float = STOP_TIMEOUT) -> None:
        """SIGINT to every child at once, one shared deadline, then SIGKILL to the rest: the
        whole graph stops within the timeout however loaded the machine is."""
        for child in reversed(self.children):
            child.signal_group(signal.SIGINT)
        deadline = time.monotonic() + timeout
        for child in reversed(self.children):
            child.reap(deadline)


class ChildDied(RuntimeError):
    def __init__(self, child: Child):
        code = child.exit_code()
        why = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        super().__init__(f"node '{child.name}' died ({why}); its last log lines "
                         f"({child.log_path}):\n{child.last_lines()}")
        self.child = child


def build_graph(only: list[str], config: dict[str, Any], env_spec: str, run_dir: Path,
                mavlink_port: int, autopilot: str | None = None) -> Graph:
    """The children: drone-sitl on a local UDP port and the bridge pointed at it, or with
    `autopilot` no simulator and the bridge pointed at that vehicle."""
    params = write_ros_params(config, run_dir / "params.yaml")
    graph = Graph()
    for name in only:
        if name == "sitl":
            env = load_environment_cached(env_spec)
            home = environment_home(env_spec)
            argv = sitl_argv(config, f"udpin:127.0.0.1:{mavlink_port}", home,
                             map_reach(env) + 50.0)
        else:
            argv = [str(BIN / NODES[name]), "--ros-args", "--params-file", str(params)]
            if name == "bridge":
                address = autopilot or f"udpout:127.0.0.1:{mavlink_port}"
                argv += ["-p", f"mavlink_address:={address}"]
        graph.children.append(Child(name, argv, run_dir / f"{name}.log"))
    return graph


def map_reach(env: Environment) -> float:
    """The farthest the map's region reaches from its home cell, m."""
    home = env.graph.nodes[env.home_cell]["enu"]
    return max((((e - home[0]) ** 2 + (n - home[1]) ** 2) ** 0.5 for e, n in env.region),
               default=0.0)


def environment_home(env_spec: str) -> tuple[float, float]:
    """Latitude and longitude of the environment's home cell: where the vehicle boots."""
    env = load_environment_cached(env_spec)
    return env.graph.nodes[env.home_cell]["latlon"]


_ENVIRONMENTS: dict[str, Environment] = {}


def load_environment_cached(env_spec: str) -> Environment:
    from osm_map_server.environment import load_environment

    if env_spec not in _ENVIRONMENTS:
        _ENVIRONMENTS[env_spec] = load_environment(env_spec)
    return _ENVIRONMENTS[env_spec]


# --------------------------------------------------------------------------- the ROS side

def supervisor_name(only: list[str]) -> str:
    """The supervisor's node name: fixed (never from a PID), so tools can find it. A partial
    graph (--only) adds its part, so two bringups splitting one graph never share a name."""
    if set(only) == set(NODES):
        return SUPERVISOR_NAME
    return "_".join([SUPERVISOR_NAME, *(n for n in NODES if n in only)])


_stop_signal: str | None = None
"""The signal that asked bringup to stop, once one has. Its handler raises KeyboardInterrupt, but
Python drops an exception raised while a finalizer (``__del__``) runs, so the spin loop checks
this too: a Ctrl-C lost that way left bringup serving until it was killed."""


def _interrupt(signum: int, _frame: Any) -> None:
    global _stop_signal
    _stop_signal = signal.Signals(signum).name
    raise KeyboardInterrupt(_stop_signal)


class Supervisor:
    """The bringup's own ROS node: readiness checks, and one instruction followed to its end."""

    def __init__(self, graph: Graph | None, name: str = f"{SUPERVISOR_NAME}_send"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import NavSatFix
        from std_msgs.msg import String

        from drone_bridge.interfaces import drone_status_from_json, mission_status_from_json
        from ltl_parser_node.interfaces import result_from_json as parse_result_from_json
        from ltl_planner_node.interfaces import result_from_json as plan_result_from_json
        from osm_map_server.interfaces import LATCHED_QOS
        from osm_map_server.ros_node import BURST_DEPTH, guarded

        # A context of its own, so that several supervisors (tests) can live in one process.
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self.node = rclpy.create_node(name, context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self.node)
        self.graph = graph
        self.map_json: str | None = None
        self.vehicle_status: dict[str, Any] = {}
        readers = {"/ltl/result": parse_result_from_json, "/plan/result": plan_result_from_json,
                   "/mission/status": mission_status_from_json}
        self.results: dict[str, collections.deque[dict[str, Any]]] = {
            topic: collections.deque(maxlen=RESULTS_KEPT) for topic in readers}
        self.track: collections.deque[tuple[float, float]] = collections.deque(
            maxlen=RESULTS_KEPT)
        self.instruction_pub = self.node.create_publisher(String, "/instruction", BURST_DEPTH)
        subscriptions = [
            (String, "/map/graph", self._on_map, LATCHED_QOS),
            (String, "/drone/status", self._reader(drone_status_from_json, self._on_vehicle),
             BURST_DEPTH),
            (NavSatFix, "/drone/fix", self._on_fix, 10),
            *((String, topic, self._reader(read, self.results[topic].append), BURST_DEPTH)
              for topic, read in readers.items())]
        for msg_type, topic, callback, qos in subscriptions:
            self.node.create_subscription(msg_type, topic, guarded(self.node, topic, callback),
                                          qos)

    def _reader(self, read: Callable[[str], dict[str, Any]],
                keep: Callable[[dict[str, Any]], None]) -> Callable[[Any], None]:
        """A callback that reads and checks a message, keeps it, and logs (then ignores) one
        that does not read."""
        def on_message(msg) -> None:
            try:
                payload = read(msg.data)
            except ValueError as err:
                self.node.get_logger().warning(f"ignoring a bad message: {err}")
                return
            keep(payload)
        return on_message

    def _on_map(self, msg) -> None:
        self.map_json = msg.data

    def _on_vehicle(self, status: dict[str, Any]) -> None:
        self.vehicle_status = status

    def _on_fix(self, msg) -> None:
        self.track.append((msg.latitude, msg.longitude))

    def spin_until(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until condition() holds, watching the children; raise on a deadline or a death."""
        deadline = time.monotonic() + timeout
        while not condition():
            if _stop_signal is not None:
                raise KeyboardInterrupt(_stop_signal)
            if self.graph is not None and (dead := self.graph.dead_child()) is not None:
                raise ChildDied(dead)
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
            self._executor.spin_once(timeout_sec=0.05)

    def wait_ready(self, nodes: list[str], timeout: float) -> None:
        """Every started ROS node discovered, the map latched, a vehicle heartbeat seen."""
        wanted = {n for n in nodes if n in ROS_NODES}
        self.spin_until(lambda: wanted <= set(self.node.get_node_names()), timeout,
                        f"nodes {sorted(wanted)} to come up")
        if "map_server" in nodes:
            self.spin_until(lambda: self.map_json is not None, timeout, "the latched map")
        if "bridge" in nodes:
            self.spin_until(lambda: self.vehicle_status.get("link") == "connected", timeout,
                            "a vehicle heartbeat on /drone/status")

    def send(self, text: str, instruction_id: str, timeout: float,
             dry_run: bool = False) -> None:
        """Publish an instruction; a dry run is parsed and answered but not flown."""
        from std_msgs.msg import String

        self.spin_until(lambda: self.instruction_pub.get_subscription_count() > 0, timeout,
                        "a parser subscribed to /instruction")
        payload = {"id": instruction_id, "text": text, **({"dry_run": True} if dry_run else {})}
        results = self.results["/ltl/result"]  # in place: the subscription appends to it
        kept = [r for r in results if r.get("id") != instruction_id]
        results.clear()
        results.extend(kept)
        self.instruction_pub.publish(String(data=json.dumps(payload)))

    def await_publishers(self, topics: Sequence[str], timeout: float) -> None:
        """A publisher discovered on each topic: results are not latched, so an answer
        published before this node's subscription matched its publisher would be lost."""
        for topic in topics:
            self.spin_until(lambda: self.node.count_publishers(topic) > 0, timeout,
                            f"a publisher on {topic}")

    def result(self, topic: str, instruction_id: str,
               accept: Callable[[dict[str, Any]], bool] = lambda r: True) -> dict[str, Any] | None:
        return next((r for r in reversed(self.results[topic])
                     if r.get("id") == instruction_id and accept(r)), None)

    def await_result(self, topic: str, instruction_id: str, timeout: float, what: str,
                     accept: Callable[[dict[str, Any]], bool] = lambda r: True) -> dict[str, Any]:
        """The newest accepted message on `topic` for the instruction, waiting up to timeout."""
        self.spin_until(lambda: self.result(topic, instruction_id, accept) is not None, timeout,
                        what)
        return self.result(topic, instruction_id, accept)

    def landed(self) -> bool:
        """The vehicle reports itself on the ground and disarmed: the end of a flight."""
        return bool(self.vehicle_status.get("on_ground") and not self.vehicle_status.get("armed"))

    def close(self) -> None:
        self._executor.shutdown()
        self.node.destroy_node()
        self._context.shutdown()


def is_plan(result: dict[str, Any]) -> bool:
    """A /plan/result that is a plan, not a later notice that it was superseded."""
    return not result.get("superseded")


def mission_ended(status: dict[str, Any]) -> bool:
    return status.get("state") in MISSION_ENDS


def confirm_reading(parsed: dict[str, Any], ask: Callable[[str], str] = input) -> bool:
    """Show what the parser understood (and the other readings) and ask whether to fly it."""
    print(f"read back   : {parsed.get('readback')}")
    if parsed.get("ambiguous"):
        print("ambiguous   : the instruction can also be read as")
    for alternative in parsed.get("alternatives", []) if parsed.get("ambiguous") else []:
        print(f"              {alternative['readback']}")
    try:
        return ask("fly this? [y/N] ").strip().lower() in ("y", "yes")
    except EOFError:
        return False


def fly_instruction(sup: Supervisor, text: str, timeout: float, follow_flight: bool,
                    confirm: bool = False) -> dict:
    """Send one instruction and follow it through parser, planner and flight; the summary.
    With confirm, it is first parsed as a dry run, and flown only when the user says yes."""
    instruction_id = f"bringup-{os.getpid()}-{int(time.time())}"
    summary: dict[str, Any] = {"id": instruction_id, "instruction": text}
    sup.await_publishers(("/ltl/result", "/plan/result") +
                         (("/mission/status",) if follow_flight else ()), timeout)
    if confirm:
        sup.send(text, instruction_id, timeout, dry_run=True)
        summary["parse"] = sup.await_result("/ltl/result", instruction_id, timeout,
                                            "the parser's reading")
        if summary["parse"].get("error"):
            return summary
        if not confirm_reading(summary["parse"]):
            summary["declined"] = True
            return summary
    sup.send(text, instruction_id, timeout)
    started = time.monotonic()
    parsed = sup.await_result("/ltl/result", instruction_id, timeout, "the parser's result")
    summary["parse"] = parsed
    if parsed.get("error"):
        return summary
    summary["plan"] = sup.await_result("/plan/result", instruction_id, timeout,
                                       "the planner's result", is_plan)
    if summary["plan"].get("error") or not follow_flight:
        return summary
    sup.track.clear()
    summary["mission"] = sup.await_result("/mission/status", instruction_id, timeout,
                                          "the flight to end", mission_ended)
    summary["flight_seconds"] = time.monotonic() - started
    if summary["mission"]["state"] == "done":
        sup.spin_until(sup.landed, timeout, "the vehicle to land and disarm")
    summary["vehicle"] = dict(sup.vehicle_status)
    summary["track"] = list(sup.track)
    return summary


def print_summary(summary: dict[str, Any]) -> None:
    parse, plan, mission = (summary.get(k) or {} for k in ("parse", "plan", "mission"))
    print(f"instruction : {summary['instruction']}")
    if parse.get("error"):
        print(f"parse error : {parse['error']}")
        return
    if summary.get("declined"):
        print("not flown   : the reading was not confirmed")
        return
    print(f"formula     : {parse.get('postfix')}")
    print(f"infix       : {parse.get('infix')}")
    print(f"read back   : {parse.get('readback')}")
    if plan.get("error"):
        print(f"plan error  : {plan['error']}")
        return
    print(f"landmarks   : {' -> '.join(plan.get('landmarks', []))}")
    print(f"plan        : {len(plan.get('cells', []))} cells, {plan.get('cost', 0):.0f} m")
    if mission:
        print(f"mission     : {mission['total']} items ({mission['waypoints']} waypoints), "
              f"reached {len(mission['items_reached'])}; landmarks reached: "
              f"{' -> '.join(mission['landmarks_reached'])}")
        print(f"flight time : {summary['flight_seconds']:.1f} s wall clock")
        vehicle = summary.get("vehicle") or {}
        print(f"end state   : mission {mission['state']}"
              f"{': ' + mission['error'] if mission.get('error') else ''}; vehicle "
              f"{vehicle.get('mode')}, {'armed' if vehicle.get('armed') else 'disarmed'}, "
              f"{'on the ground' if vehicle.get('on_ground') else 'airborne'}")


def render_summary(env_spec: str, summary: dict[str, Any], out: Path) -> None:
    from osm_map_server.render import render_map

    plan = summary.get("plan") or {}
    render_map(load_environment_cached(env_spec), out, path_cells=plan.get("cells"),
               track_latlon=summary.get("track"), title=summary["instruction"])
    print(f"map         : {out}")


# --------------------------------------------------------------------------- main

def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="helsinki",
                    help="environment: a registry name, an OSM file or a landmarks.json")
    ap.add_argument("--center", metavar="LAT,LON",
                    help="region centre in degrees (an OSM file needs one; replaces a "
                         "registered environment's)")
    ap.add_argument("--radius", type=float, metavar="METRES",
                    help="region radius or half side (an OSM file needs one)")
    ap.add_argument("--instruction", help="fly this one instruction to completion, then stop")
    ap.add_argument("--confirm", action="store_true",
                    help="with --instruction or --send: show the read-back first and fly only "
                         "on yes")
    ap.add_argument("--send", metavar="TEXT",
                    help="start nothing: send TEXT to the running graph in ROS_DOMAIN_ID, wait")
    ap.add_argument("--only", help=f"comma-separated subset of {','.join(NODES)}")
    ap.add_argument("--config", type=Path, help="parameters YAML (default: per environment)")
    ap.add_argument("--autopilot", type=parse_autopilot, metavar="ADDRESS",
                    help="fly this external vehicle instead of starting drone-sitl: "
                         "tcp:HOST:PORT (ArduCopter SITL: tcp:127.0.0.1:5760), udpin:HOST:PORT "
                         "(PX4 SITL: udpin:0.0.0.0:14540), udpout:HOST:PORT, or a serial "
                         "device (/dev/ttyACM0, /dev/ttyUSB0,57600)")
    ap.add_argument("--mavlink-port", type=int,
                    help="UDP port between bridge and SITL (default: a free one; with --only "
                         "split across two bringups, give both the same port)")
    ap.add_argument("--run-dir", type=Path, help="where logs and the map PNG go")
    ap.add_argument("--speedup", type=float, help="simulated time per wall-clock second (SITL)")
    ap.add_argument("--timeout", type=float, default=180.0, help="seconds per waiting step")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    domain = os.environ.get("ROS_DOMAIN_ID")
    domain_id = int(domain) if domain else pick_domain_id()
    os.environ.update(ros_environment(domain_id))
    if not domain:
        print(f"ROS_DOMAIN_ID={domain_id}  (export it in another terminal to join this graph)")
    if args.send:
        return run_send(args)
    only = args.only.split(",") if args.only else [
        n for n in NODES if not (args.autopilot and n == "sitl")]
    unknown = sorted(set(only) - set(NODES))
    if unknown:
        print(f"error: unknown node(s) {unknown}; choose from {','.join(NODES)}", file=sys.stderr)
        return 2
    if args.autopilot and "sitl" in only:
        print("error: --autopilot flies an external vehicle: drop sitl from --only",
              file=sys.stderr)
        return 2
    run_dir = args.run_dir or ROOT / "runs" / time.strftime("%Y%m%d-%H%M%S")
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        env_spec = run_environment(args.env, args.center, args.radius, run_dir)
        load_environment_cached(env_spec)  # a bad map is one error line, before any process
        config = load_config(env_spec, args.config)
    except (OSError, yaml.YAMLError) as err:  # MapError is an OSError too
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.speedup:
        config["sitl"]["speedup"] = args.speedup
    port = args.mavlink_port or free_udp_port()
    graph = build_graph(only, config, env_spec, run_dir, port, args.autopilot)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _interrupt)
    print(f"starting {', '.join(only)} (logs in {run_dir}, parameters from {config['path']})")
    graph.start(os.environ.copy())
    sup = None
    try:
        sup = Supervisor(graph, supervisor_name(only))
        sup.wait_ready(only, args.timeout)
        print("graph ready: every node up, map latched, vehicle heartbeat"
              if {"map_server", "bridge"} <= set(only) else "graph ready")
        if args.instruction:
            summary = fly_instruction(sup, args.instruction, args.timeout, "bridge" in only,
                                      args.confirm)
            print_summary(summary)
            if "plan" in summary:
                render_summary(env_spec, summary, run_dir / "flight.png")
            mission = summary.get("mission") or {}
            ok = not (summary["parse"].get("error") or (summary.get("plan") or {}).get("error")
                      or mission.get("error"))
            return 0 if ok else 1
        print("serving /instruction; Ctrl-C to stop")
        sup.spin_until(lambda: False, float("inf"), "Ctrl-C")
        return 0
    except ChildDied as died:
        print(f"error: {died}\nshutting the graph down", file=sys.stderr)
        return 1
    except TimeoutError as err:
        print(f"error: {err}\nshutting the graph down (logs in {run_dir})", file=sys.stderr)
        return 1
    except KeyboardInterrupt as stop:
        print(f"{stop.args[0] if stop.args else 'Ctrl-C'}: shutting the graph down")
        return 130
    finally:
        # The nodes first: nothing in closing bringup's own node may keep them running.
        graph.stop()
        print("every node stopped")
        if sup is not None:
            sup.close()


def run_send(args: argparse.Namespace) -> int:
    """Join the running graph, send one instruction, follow it to its end."""
    sup = Supervisor(None)
    try:
        summary = fly_instruction(sup, args.send, args.timeout, follow_flight=True,
                                  confirm=args.confirm)
        print_summary(summary)
        return 0 if not (summary["parse"].get("error") or
                         (summary.get("plan") or {}).get("error")) else 1
    except TimeoutError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        sup.close()


if __name__ == "__main__":
    sys.exit(main())
