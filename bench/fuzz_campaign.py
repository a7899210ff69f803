"""Fuzz campaign against the running graph (issue 12's targets): the whole graph is brought up
(bringup.py: SITL, map server, planner, parser, bridge), then fed

  1. every killer message (tests/fuzz_inputs.KILLERS) on every topic a node or bringup reads,
  2. fuzzed instructions on /instruction, in bursts of 300 published in well under a second,
  3. fuzzed tasks (with their parser ids) at 20/s on /ltl/task, a heavy search every 100,

and afterwards, with the graph stopped, every bad map file through `bringup.py --env` and a
parser process on every broken model folder. It prints node deaths, tracebacks in any log,
errors the callback guards caught, and how many messages and ids were answered.

Run by hand (long: about 10-30 minutes on 2 shared cores):
    .venv/bin/python bench/fuzz_campaign.py [--instructions 10000] [--tasks 1000] [--seed 0]
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import bringup  # noqa: E402
from fuzz_inputs import (ID_KILLERS, KILLERS, bad_landmark_lists, bad_model_folders,  # noqa: E402
                         fuzzed_instruction, fuzzed_task, heavy_task, instruction_killers)

BURST = 300
ANSWER_S = 600.0  # wait at most this long for the answers of one phase
GUARD_MARK = "unexpected "  # what osm_map_server.ros_node.guarded logs for a caught error


class Campaign:
    """The campaign's own ROS endpoints (on the bringup Supervisor's node) and its counts."""

    def __init__(self, sup: bringup.Supervisor):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg
        from sensor_msgs.msg import NavSatFix
        from std_msgs.msg import String

        import rclpy

        from ltl_parser_node.interfaces import result_from_json as parse_result_from_json
        from ltl_planner_node.interfaces import result_from_json as plan_result_from_json
        from osm_map_server.interfaces import LATCHED_QOS
        from osm_map_server.ros_node import BURST_DEPTH

        self.sup, self.String = sup, String
        self.PathMsg, self.PoseStamped, self.NavSatFix = PathMsg, PoseStamped, NavSatFix
        node = sup.node
        # The campaign's own killers come back on these topics: its supervisor ignores them
        # quietly, and its counts take only well-formed results.
        node.get_logger().set_level(rclpy.logging.LoggingSeverity.ERROR)
        self.parse_results: list[dict] = []
        self.plan_results: list[dict] = []
        for topic, read, kept in (("/ltl/result", parse_result_from_json, self.parse_results),
                                  ("/plan/result", plan_result_from_json, self.plan_results)):
            node.create_subscription(String, topic, lambda m, r=read, k=kept: _keep(r, m, k),
                                     BURST_DEPTH)
        self.pubs = {topic: node.create_publisher(String, topic, BURST_DEPTH) for topic in (
            "/instruction", "/ltl/task", "/ltl/result", "/plan/result", "/mission/status",
            "/drone/status")}
        self.pubs["/map/graph"] = node.create_publisher(String, "/map/graph", LATCHED_QOS)
        self.path_pub = node.create_publisher(PathMsg, "/plan/path", 10)
        self.fix_pub = node.create_publisher(NavSatFix, "/drone/fix", 10)
        sup.spin_until(lambda: all(p.get_subscription_count() > 0 for p in self.pubs.values()),
                       60, "a subscriber on every topic")

    def publish(self, topic: str, text: str) -> None:
        self.pubs[topic].publish(self.String(data=text))

    def pause(self, seconds: float) -> None:
        """Spin (taking messages) for `seconds`: the campaign's sending rate."""
        until = time.monotonic() + seconds
        self.sup.spin_until(lambda: time.monotonic() >= until, seconds + 10, "a pause")

    def wait(self, condition: Callable[[], bool], what: str) -> bool:
        try:
            self.sup.spin_until(condition, ANSWER_S, what)
        except TimeoutError as err:
            print(f"  !! {err}")
            return False
        return True

    # ---- 1. killers everywhere ----
    def killers(self) -> None:
        before, sent = len(self.parse_results), 0
        instructions = [*KILLERS.values(), *instruction_killers("k").values(), *ID_KILLERS]
        for raw in instructions:
            self.publish("/instruction", raw)
        for topic in self.pubs:
            if topic != "/instruction":
                for raw in KILLERS.values():
                    self.publish(topic, raw)
                    sent += 1
                    if topic == "/map/graph":  # latched, depth 1: give each time to be read
                        self.pause(0.2)
        for x, y in ((float("nan"), 0.0), (1e300, 0.0), (0.0, float("inf"))):
            path = self.PathMsg()
            path.header.frame_id = "map"
            pose = self.PoseStamped()
            pose.pose.position.x, pose.pose.position.y = x, y
            path.poses.append(pose)
            self.path_pub.publish(path)
            self.fix_pub.publish(self.NavSatFix(latitude=x, longitude=y))
            sent += 2
        ok = self.wait(lambda: len(self.parse_results) - before >= len(instructions),
                       "an answer to every killer instruction")
        answered = len(self.parse_results) - before
        print(f"killers: {len(instructions)} on /instruction, {sent} more on "
              f"{len(self.pubs) - 1} other String topics, /plan/path and /drone/fix; "
              f"/instruction answers {answered}/{len(instructions)}"
              f"{'' if ok else ' (timed out)'}")

    # ---- 2. fuzzed instructions ----
    def instructions(self, count: int, rng: random.Random, names: list[str]) -> None:
        before = len(self.parse_results)
        labelled, sent, slowest = [], 0, 0.0
        while sent < count:
            n = min(BURST, count - sent)
            started = time.perf_counter()
            for i in range(n):
                if rng.random() < 0.2:  # a good instruction with an id that must come back
                    ident = f"fz-{sent + i}"
                    labelled.append(ident)
                    raw = json.dumps({"id": ident, "text": f"Go to {rng.choice(names)}"})
                else:
                    raw = fuzzed_instruction(rng, names)
                self.publish("/instruction", raw)
            published = time.perf_counter() - started
            sent += n
            if not self.wait(lambda: len(self.parse_results) - before >= sent,
                             f"answers to {sent} instructions"):
                break
            slowest = max(slowest, published)
        results = self.parse_results[before:]
        ids = Counter(r["id"] for r in results)
        kinds = Counter((r["error"] or "parsed").split(":")[0][:40] for r in results)
        print(f"fuzzed instructions: {sent} sent in bursts of {BURST} (each published in at "
              f"most {slowest:.2f} s), {len(results)} answers; labelled ids answered "
              f"{sum(ids[i] == 1 for i in labelled)}/{len(labelled)}; busy answers "
              f"{kinds.get('busy', 0)}")
        print("  answers by kind: " + ", ".join(f"{k} {v}" for k, v in kinds.most_common(8)))

    # ---- 3. fuzzed tasks during heavy searches ----
    def tasks(self, count: int, rng: random.Random, props: list[str]) -> None:
        before = len(self.plan_results)
        sent = []
        for n in range(count):
            task = heavy_task(props) if n % 100 == 0 else fuzzed_task(rng, props)
            ident = f"ft-{n}{'-heavy' if n % 100 == 0 else ''}"
            self.publish("/ltl/result", json.dumps({  # what the parser says before a task
                "id": ident, "instruction": "fuzzed", "postfix": task, "infix": None,
                "score": 0.0, "nbest": [], "landmarks": [], "readback": None, "error": None}))
            self.publish("/ltl/task", task)
            sent.append(ident)
            self.pause(0.05)
        def answers() -> list[dict]:
            return [r for r in self.plan_results[before:] if not r["superseded"]]

        self.wait(lambda: len(answers()) >= count, f"answers to {count} tasks")
        plans = answers()
        ids = Counter(r["id"] for r in plans)
        kinds = Counter((r["error"] or "planned").split(":")[0][:40] for r in plans)
        # A task whose /ltl/result was too large to read is answered under an id of the
        # planner's own ("task-<n>"), as one the parser never announced.
        print(f"fuzzed tasks: {count} sent at 20/s ({count // 100 or 1} heavy searches among "
              f"them), {len(plans)} answers; ids answered exactly once "
              f"{sum(ids[i] == 1 for i in sent)}/{count}, the rest under the planner's own ids "
              f"{sum(1 for r in plans if r['id'].startswith('task-'))}; busy answers "
              f"{kinds.get('busy', 0)}")
        print("  answers by kind: " + ", ".join(f"{k} {v}" for k, v in kinds.most_common(6)))


def _keep(read, msg, kept: list[dict]) -> None:
    try:
        kept.append(read(msg.data))
    except ValueError:
        pass  # one of the campaign's own killers


def bad_maps(work: Path) -> None:
    files = bad_landmark_lists(work / "maps")
    clean = 0
    for what, path in files.items():
        done = subprocess.run([sys.executable, str(ROOT / "bringup.py"), "--run-dir",
                               str(work / "map-runs"), "--env", str(path)],
                              capture_output=True, text=True, timeout=300)
        one_line = done.returncode == 2 and done.stderr.startswith("error: ") \
            and "Traceback" not in done.stderr + done.stdout
        clean += one_line
        print(f"  bad map {what!r}: {done.stderr.strip()[:110]}")
    print(f"bad maps: {clean}/{len(files)} refused by bringup.py in one error line, "
          "nothing started")


def bad_models(work: Path, sup: bringup.Supervisor) -> None:
    folders = bad_model_folders(ROOT / "models" / "helsinki", work / "models")
    answered = 0
    for n, (what, folder) in enumerate(folders.items()):
        log = work / f"parser-{n}.log"
        proc = subprocess.Popen([str(Path(sys.executable).with_name("parser")), "--ros-args",
                                 "-p", "environment:=helsinki", "-p", f"model_dir:={folder}"],
                                stdout=open(log, "w"), stderr=subprocess.STDOUT)
        try:
            ident = f"model-{n}"
            sup.send("Go to the Ateneum", ident, 60)
            result = sup.await_result("/ltl/result", ident, 60, "the broken model's answer")
            alive = proc.poll() is None
            ok = alive and "failed to load" in (result["error"] or "") \
                and "Traceback" not in log.read_text()
            answered += ok
            print(f"  model {what!r}: {'alive' if alive else 'DEAD'}, {result['error'][:110]}")
        except TimeoutError as err:
            print(f"  model {what!r}: {err}")
        finally:
            proc.send_signal(2)
            proc.wait(30)
    print(f"bad models: {answered}/{len(folders)} parser processes stayed up and answered "
          "the load error")


def log_figures(run_dir: Path, graph_out: Path) -> None:
    logs = [*run_dir.glob("*.log"), graph_out]
    def counts(mark: str) -> str:
        found = {p.name: p.read_text(errors="replace").count(mark) for p in logs}
        return f"{sum(found.values())} {({k: v for k, v in found.items() if v}) or ''}"

    deaths = graph_out.read_text(errors="replace").count(" died (")
    print(f"node deaths: {deaths}; tracebacks in logs: {counts('Traceback')}; errors caught "
          f"by the callback guards: {counts(GUARD_MARK)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--instructions", type=int, default=10_000)
    ap.add_argument("--tasks", type=int, default=1_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    domain = os.environ.get("ROS_DOMAIN_ID")
    os.environ.update(bringup.ros_environment(int(domain) if domain else
                                              bringup.pick_domain_id()))
    env = bringup.load_environment_cached("helsinki")
    work = Path(tempfile.mkdtemp(prefix="fuzz-campaign-"))
    run_dir, graph_out = work / "graph", work / "bringup.out"
    run_dir.mkdir()
    print(f"machine: {os.cpu_count()} cores, shared; logs in {work}")
    graph = subprocess.Popen([sys.executable, str(ROOT / "bringup.py"), "--run-dir",
                              str(run_dir), "--speedup", "20"],
                             stdout=open(graph_out, "w"), stderr=subprocess.STDOUT)
    sup = bringup.Supervisor(None)
    rng = random.Random(args.seed)
    started = time.monotonic()
    try:
        sup.spin_until(lambda: "graph ready" in graph_out.read_text(), 300, "the graph")
        campaign = Campaign(sup)
        campaign.killers()
        campaign.instructions(args.instructions, rng, [lm.name for lm in env.landmarks])
        campaign.tasks(args.tasks, rng, [lm.proposition for lm in env.landmarks])
        print(f"graph still running after the campaign: {graph.poll() is None}")
    finally:
        graph.send_signal(2)
        graph.wait(60)
    log_figures(run_dir, graph_out)
    bad_maps(work)
    bad_models(work, sup)
    sup.close()
    print(f"campaign took {time.monotonic() - started:.0f} s wall clock")


if __name__ == "__main__":
    main()
