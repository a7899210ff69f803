"""Weakly supervised training on a handful of real (instruction, trajectory) pairs."""
import json
import time

import pytest
import torch

from ltl_planner_node import ltl
from ltl_parser_node.data import load_city
from ltl_parser_node.model import SemanticParser
from ltl_parser_node.train import (CityTask, Rewarder, TrainConfig, Trainer, epoch_lr, main,
                                   proposals, sequence_formula)
from osm_map_server.environment import load_environment
from ros_graph import shared_data

torch.set_num_threads(1)
N_TRAIN = 16


@pytest.fixture(scope="module")
def cambridge():
    folder = shared_data("rss2020-osm", "cambridge")
    data = load_city(folder / "landmarks.json", folder / "train.tsv")
    task = CityTask(data, load_environment(str(folder / "landmarks.json")))
    short = [ex for ex in data.examples if len(ex.utterance) < 90]
    return task, short[:N_TRAIN], short[N_TRAIN:N_TRAIN + 8]


def tiny_trainer(cambridge, **overrides) -> Trainer:
    task, train, dev = cambridge
    return Trainer(task, train, dev,
                   TrainConfig(**{"epochs": 4, "seed": 1, "batch_size": 1, **overrides}))


def test_sequence_formula_and_proposals_are_ordered_visits():
    assert sequence_formula(["at_a", "at_b", "at_c"], anchored=True) == "at_a at_b at_c F & F &"
    assert sequence_formula(["at_a", "at_b"], anchored=False) == "at_a at_b F & F"
    found = proposals(["at_a", "at_b"], max_tokens=24)
    assert "at_b at_a F &" in found and "at_a F" in found
    assert "at_a F at_b ! G &" in found  # go to A, never over B
    assert proposals([], max_tokens=24) == []


def test_rewards_follow_the_trajectory_and_its_alternative(cambridge):
    task, train, _ = cambridge
    example = next(ex for ex in train if ex.alt_trajectory and len(ex.trajectory) == 3)
    a, b, c = (task.propositions[i] for i in example.trajectory)
    reward = Rewarder(task, ("trace", "prefix", "planner"))
    assert reward(0, example, f"{a} {b} {c} F & F &", {a, b, c}) > 0
    assert reward(0, example, f"{c} {b} {a} F & F &", {a, b, c}) == 0  # wrong order
    assert reward(0, example, f"{a} F", {a, b, c}) == 0  # ends too early
    with pytest.raises(ValueError, match="unknown signal"):
        Rewarder(task, ("trace", "labels"))


def test_a_flight_that_ends_rewards_the_visit_not_the_patrol(cambridge):
    # under LTLf G F c holds on any flight ending at c; the planner would patrol c forever
    task, train, _ = cambridge
    example = next(ex for ex in train if len(ex.trajectory) >= 2)
    goal = task.propositions[example.trajectory[-1]]
    reward = Rewarder(task, ("trace",))
    assert reward(0, example, f"{goal} F", {goal}) > 0
    assert reward(0, example, f"{goal} F G", {goal}) == 0


@pytest.fixture(scope="module")
def trained(cambridge, tmp_path_factory):
    """One tiny run (16 pairs, 4 epochs) shared by the tests that need a trained model."""
    out = tmp_path_factory.mktemp("tiny")
    trainer = tiny_trainer(cambridge)
    trainer.fit(out, time.monotonic())
    trainer.save_model(out, 1.0)
    return trainer, out


def test_a_tiny_training_run_raises_the_reward_rate(trained):
    trainer, out = trained
    rates = [h["reward_rate"] for h in trainer.history]
    assert len(rates) == 4
    assert rates[-1] > rates[0] + 0.3, rates
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["dev"]["epoch"] >= 1 and len(metrics["history"]) == 4


def test_a_trained_model_reads_typod_landmark_names(trained):
    parser = SemanticParser.load(trained[1])
    for text, goal in [("Go from Jackson Bulding to Edgerton Huose", "at_edgerton_house"),
                       ("start at the jackson, fly to CLARK BUILDNG", "at_clark_building"),
                       ("Go from Clark Building to Middlesx Lounge", "at_middlesex_lounge")]:
        best = ltl.parse_postfix(parser.parse(text)[0].postfix)
        assert goal in ltl.propositions(best), (text, parser.parse(text)[:3])


def test_training_is_deterministic_under_a_seed_and_resumable(cambridge, tmp_path):
    task, train, dev = cambridge
    def trainer(epochs):
        return Trainer(task, train[:6], dev[:2], TrainConfig(epochs=epochs, seed=3, batch_size=2))
    straight = trainer(2)
    straight.fit(tmp_path / "a", time.monotonic())
    first = trainer(1)
    first.fit(tmp_path / "b", time.monotonic())
    resumed = trainer(2)
    resumed.load_checkpoint(tmp_path / "b")
    resumed.fit(tmp_path / "b", time.monotonic())
    for key in ("loss", "reward_rate", "dev_goal_accuracy"):
        assert [h[key] for h in resumed.history] == [h[key] for h in straight.history]
    a, b = straight.parser.network.state_dict(), resumed.parser.network.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_the_learning_rate_falls_over_the_last_epochs_to_its_end_value(cambridge, tmp_path):
    config = TrainConfig(epochs=5, lr=1e-3, decay_epochs=2, lr_end=1e-5)
    assert [epoch_lr(config, e) for e in range(1, 6)] == pytest.approx(
        [1e-3, 1e-3, 1e-3, 1e-4, 1e-5])
    assert epoch_lr(TrainConfig(epochs=5, lr=1e-3), 5) == 1e-3  # no decay by default
    task, train, dev = cambridge
    trainer = Trainer(task, train[:4], dev[:2], TrainConfig(
        epochs=3, seed=3, batch_size=2, decay_epochs=2, lr_end=1e-5))
    trainer.fit(tmp_path, time.monotonic())
    assert [h["lr"] for h in trainer.history] == pytest.approx([1e-3, 1e-4, 1e-5])
    assert trainer.optimizer.param_groups[0]["lr"] == pytest.approx(1e-5)  # what Adam used


def test_the_command_line_trains_and_writes_a_loadable_model(tmp_path, capsys):
    folder = shared_data("rss2020-osm", "providence")
    tsv = tmp_path / "train.tsv"
    lines = (folder / "train.tsv").read_text().splitlines()
    tsv.write_text("\n".join(lines[:25]) + "\n")
    (tmp_path / "paths.json").write_text((folder / "paths.json").read_text())
    out = tmp_path / "model"
    assert main(["--landmarks", str(folder / "landmarks.json"), "--tsv", str(tsv),
                 "--out", str(out), "--epochs", "1"]) == 0
    assert {"model.safetensors", "config.json", "vocab.json", "metrics.json"} <= {
        p.name for p in out.iterdir()}
    assert json.loads(capsys.readouterr().out)["dev"]["n"] > 0
    SemanticParser.load(out).parse("Go from Brown Bear to Starbucks")
    assert main(["--landmarks", str(tmp_path / "missing.json"), "--tsv", str(tsv),
                 "--out", str(out)]) == 2
