"""Bursts are answered in full (real processes, real DDS): every instruction of a burst of 300,
and every task sent at 20/s while a search of several seconds runs, gets exactly one result
with its id, a real one or a clear "busy" error when the node's bounded queue is full."""
from __future__ import annotations

import json
import random
import time
from collections import Counter

import pytest
from std_msgs.msg import String

from fuzz_inputs import fuzzed_task, heavy_task
from osm_map_server.environment import load_environment
from osm_map_server.interfaces import environment_to_json
from ros_graph import spin_until
from test_parser_node import Client, build_tiny_model, envelope, start_parser
from test_planner_node import PLANNER, Wire

BURST = 300
ANSWER_S = 180.0  # a deadline for a loaded machine, never asserted as a duration


@pytest.fixture(scope="module")
def helsinki():
    return load_environment("helsinki")


def answered_once(results: list[dict], ids: list[str]) -> Counter:
    """Each id answered exactly once; the errors, counted by their first word."""
    counts = Counter(r["id"] for r in results)
    assert all(counts[i] == 1 for i in ids), {i: counts[i] for i in ids if counts[i] != 1}
    return Counter(r["error"].split(":")[0] for r in results if r["error"])


def burst(client: Client, helsinki, prefix: str) -> list[str]:
    names = [lm.name for lm in helsinki.landmarks]
    ids = [f"{prefix}-{n}" for n in range(BURST)]
    for n, instruction_id in enumerate(ids):
        client.pub.publish(String(data=envelope(instruction_id, f"Go to {names[n % 16]}")))
    return ids


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    return build_tiny_model(tmp_path_factory.mktemp("tiny-model"))


def test_a_burst_of_300_instructions_is_answered_in_full(spawn, ros_node, helsinki,
                                                         model_dir) -> None:
    proc = start_parser(spawn, "environment:=helsinki", f"model_dir:={model_dir}",
                        "beam_size:=3")
    client = Client(ros_node)
    client.wait_for_parser(proc)
    ids = burst(client, helsinki, "b")
    spin_until(ros_node, lambda: len(client.results) >= BURST, ANSWER_S, "300 answers")
    errors = answered_once(client.results, ids)
    assert not errors, errors  # the queue holds the whole burst: every one parsed
    assert proc.popen.poll() is None


def test_past_the_queue_a_burst_is_answered_busy(spawn, ros_node, helsinki, model_dir) -> None:
    proc = start_parser(spawn, "environment:=helsinki", f"model_dir:={model_dir}",
                        "beam_size:=3", "max_queued:=5")
    client = Client(ros_node)
    client.wait_for_parser(proc)
    ids = burst(client, helsinki, "q")
    spin_until(ros_node, lambda: len(client.results) >= BURST, ANSWER_S, "300 answers")
    errors = answered_once(client.results, ids)
    assert set(errors) == {"busy"} and errors["busy"] < BURST
    busy = next(r for r in client.results if r["error"])
    assert "instructions are waiting to be parsed" in busy["error"]
    assert busy["instruction"].startswith("Go to ")
    assert proc.popen.poll() is None


def start_planner(spawn, ros_node, helsinki, *params: str) -> tuple[Wire, object]:
    wire = Wire(ros_node)
    proc = spawn(PLANNER, "--ros-args", "-p", "id_wait:=2.0",
                 *(a for p in params for a in ("-p", p)), name="planner")
    spin_until(ros_node, lambda: wire.task.get_subscription_count() > 0
               and wire.parse.get_subscription_count() > 0
               and ros_node.count_publishers("/plan/result") > 0, 60, "the planner")
    wire.graph.publish(String(data=environment_to_json(helsinki)))
    wire.send("at_porthania F", "warm-up")
    assert wire.result("warm-up")["error"] is None
    return wire, proc


def tasks_at_20_per_s(wire: Wire, helsinki, count: int) -> list[str]:
    """A heavy search first, then `count` fuzzed tasks at 20/s, each with its parser id."""
    rng = random.Random(12)
    props = [lm.proposition for lm in helsinki.landmarks]
    sent = [("heavy", heavy_task(props))]
    sent += [(f"t-{n}", fuzzed_task(rng, props)) for n in range(count)]
    for instruction_id, task in sent:
        wire.parse.publish(String(data=json.dumps({"id": instruction_id, "postfix": task})))
        wire.task.publish(String(data=task))
        time.sleep(0.05)  # the sending rate under test, not a wait for the planner
    return [i for i, _ in sent]


def test_tasks_sent_during_a_long_search_are_all_answered(spawn, ros_node, helsinki) -> None:
    wire, proc = start_planner(spawn, ros_node, helsinki)
    ids = tasks_at_20_per_s(wire, helsinki, 100)
    spin_until(ros_node, lambda: {r["id"] for r in wire.results} >= set(ids), ANSWER_S,
               "every task's result")
    plans = [r for r in wire.results if not r["superseded"]]
    errors = answered_once(plans, ids)
    assert "busy" not in errors, errors
    assert proc.popen.poll() is None and "Traceback" not in proc.output()


def test_tasks_past_the_queue_are_answered_busy(spawn, ros_node, helsinki) -> None:
    wire, proc = start_planner(spawn, ros_node, helsinki, "max_queued:=3")
    ids = tasks_at_20_per_s(wire, helsinki, 40)
    spin_until(ros_node, lambda: {r["id"] for r in wire.results} >= set(ids), ANSWER_S,
               "every task's result")
    errors = answered_once([r for r in wire.results if not r["superseded"]], ids)
    assert errors["busy"] > 0, errors
    assert proc.popen.poll() is None and "Traceback" not in proc.output()
