"""The parser node over real DDS: a `parser` process with a real (tiny, untrained) seq2seq model
answers good and bad instructions on /ltl/result (same id back), publishes /ltl/task for good
ones only, keeps serving after bad input, and stays up answering errors without a model."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch
from std_msgs.msg import String

from ltl_parser_node.interfaces import (INSTRUCTION_TOPIC, RESULT_TOPIC, TASK_TOPIC,
                                        environment_landmarks, result_from_json)
from ltl_parser_node.model import ModelConfig, SemanticParser, Vocabulary
from ltl_parser_node.semantics import equivalent
from ltl_planner_node import ltl
from osm_map_server.environment import load_environment
from osm_map_server.ros_node import BURST_DEPTH
from ros_graph import spin_until

PARSER = str(Path(sys.executable).parent / "parser")
GOOD = "From the Ateneum fly to Porthania, but never fly over the Kaisa-talo"
BAD = {  # id -> (text, what the error must say)
    "bad-empty": ("", "empty"),
    "bad-space": ("   \t ", "empty"),
    "bad-long": ("go to Porthania " * 70, "too long"),
    "bad-control": ("go to Porthania\x07 now", "control character"),
    "bad-unknown": ("fly to the moon and back", "no known landmark"),
}


def build_tiny_model(directory: Path) -> Path:
    """A real seq2seq parser for the helsinki landmarks, with random weights (fast to build)."""
    torch.manual_seed(0)
    landmarks = environment_landmarks(load_environment("helsinki"))
    vocab = Vocabulary.build([GOOD, "go to Porthania then Ateneum"], landmarks)
    SemanticParser(vocab, ModelConfig()).save(directory)
    return directory


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory) -> Path:
    return build_tiny_model(tmp_path_factory.mktemp("tiny-model"))


class Client:
    """The test's end of the parser's topics."""

    def __init__(self, node):
        self.node = node
        self.results: list[dict] = []
        self.tasks: list[str] = []
        self.pub = node.create_publisher(String, INSTRUCTION_TOPIC, BURST_DEPTH)
        node.create_subscription(String, RESULT_TOPIC,
                                 lambda m: self.results.append(result_from_json(m.data)),
                                 BURST_DEPTH)
        node.create_subscription(String, TASK_TOPIC, lambda m: self.tasks.append(m.data),
                                 BURST_DEPTH)

    def wait_for_parser(self, proc) -> None:
        spin_until(self.node, lambda: (self.pub.get_subscription_count() > 0
                                       and self.node.count_publishers(RESULT_TOPIC) > 0
                                       and self.node.count_publishers(TASK_TOPIC) > 0)
                   or proc.popen.poll() is not None, 60, "the parser node to be discovered")
        assert proc.popen.poll() is None, proc.output()

    def ask(self, data: str, instruction_id: str | None = None) -> dict:
        """Publish one instruction and wait for its result (by id when one is given)."""
        count = len(self.results)
        self.pub.publish(String(data=data))
        spin_until(self.node, lambda: len(self.results) > count, 30, f"a result for {data!r:.40}")
        result = self.results[count]
        if instruction_id is not None:
            assert result["id"] == instruction_id
        return result


def envelope(instruction_id: str, text: str) -> str:
    return json.dumps({"id": instruction_id, "text": text})


def start_parser(spawn, *params: str):
    args = [a for p in params for a in ("-p", p)]
    return spawn(PARSER, "--ros-args", *args, name="parser")


def test_answers_good_and_bad_instructions(spawn, ros_node, model_dir) -> None:
    proc = start_parser(spawn, "environment:=helsinki", f"model_dir:={model_dir}",
                        "beam_size:=5")
    client = Client(ros_node)
    client.wait_for_parser(proc)
    names = set(load_environment("helsinki").names.values())

    good = client.ask(envelope("good-1", GOOD), "good-1")
    assert good["error"] is None, good
    formula = ltl.parse_postfix(good["postfix"])
    assert good["infix"] == ltl.to_infix(formula)
    assert good["instruction"] == GOOD
    assert 1 <= len(good["nbest"]) <= 5 and equivalent(good["nbest"][0]["postfix"],
                                                       good["postfix"])
    assert all(ltl.parse_postfix(c["postfix"]) for c in good["nbest"])
    assert set(good["landmarks"]) <= names and good["readback"]
    spin_until(ros_node, lambda: client.tasks, 10, "the task of the good instruction")
    assert client.tasks == [good["postfix"]]

    for instruction_id, (text, reason) in BAD.items():
        bad = client.ask(envelope(instruction_id, text), instruction_id)
        assert reason in bad["error"], bad
        assert bad["postfix"] is None and bad["nbest"] == []
    malformed = client.ask(json.dumps({"id": "bad-json", "words": "go to Porthania"}),
                           "bad-json")
    assert "text" in malformed["error"]

    plain = client.ask("go to the porthania")  # plain text: an id is given by the parser
    assert plain["error"] is None and plain["id"].startswith("instr-")
    spin_until(ros_node, lambda: len(client.tasks) == 2, 10, "the task of the last instruction")
    assert client.tasks[1] == plain["postfix"]  # no task was published for any bad input
    assert proc.popen.poll() is None, proc.output()


@pytest.mark.parametrize("params, reason", [
    (("environment:=helsinki", "model_dir:=/nonexistent/model"), "failed to load"),
    (("environment:=atlantis",), "environment 'atlantis' failed to load"),
])
def test_without_a_model_every_instruction_gets_the_reason(spawn, ros_node, params,
                                                          reason) -> None:
    proc = start_parser(spawn, *params)
    client = Client(ros_node)
    client.wait_for_parser(proc)
    for n in range(2):
        result = client.ask(envelope(f"m-{n}", "go to Porthania"), f"m-{n}")
        assert reason in result["error"], result
    assert client.tasks == []
    assert proc.popen.poll() is None, proc.output()


def test_default_model_is_the_environments_in_models(spawn, ros_node) -> None:
    """Without model_dir the node loads models/<environment> (else models/general: see
    test_general_parser); a dry run is answered and not sent on to be flown."""
    proc = start_parser(spawn, "environment:=helsinki")
    client = Client(ros_node)
    client.wait_for_parser(proc)
    result = client.ask(envelope("trained-1", "Fly to the Porthania please."), "trained-1")
    assert result["error"] is None, result
    assert "Porthania" in result["landmarks"] and "Porthania" in result["readback"]
    spin_until(ros_node, lambda: client.tasks, 10, "the task")
    assert client.tasks == [result["postfix"]]
    dry = client.ask(json.dumps({"id": "dry-1", "text": "Fly to Kinopalatsi", "dry_run": True}),
                     "dry-1")
    assert dry["error"] is None and dry["dry_run"] is True, dry
    later = client.ask(envelope("after-dry", "Fly to the Ateneum"), "after-dry")
    spin_until(ros_node, lambda: len(client.tasks) == 2, 10, "the next task")
    assert client.tasks[1] == later["postfix"]  # the dry run sent no task between them
