"""Data-parallel training (`ltl-train-general --workers N`): real worker processes on loopback,
a few real Cambridge instructions."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from ltl_parser_node.model import ModelConfig
from ltl_parser_node.parallel import Group, WorkerError, launch, stratified_order
from ltl_parser_node.train import CHECKPOINT_FILE, TrainConfig
from ltl_parser_node.train_general import MEMORY_SIZE, GeneralTrainer, load_cities, main, \
    train_general
from ros_graph import shared_data

ROWS = 40
SMALL = ModelConfig(max_tokens=24, dropout=0.0)  # no dropout: the runs are comparable


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    """A data folder of one city: Cambridge's first ROWS rows, its map and paths."""
    folder, root = shared_data("rss2020-osm", "cambridge"), tmp_path_factory.mktemp("data")
    city = root / "cambridge"
    city.mkdir()
    for name in ("landmarks.json", "paths.json"):
        (city / name).write_text((folder / name).read_text())
    lines = (folder / "train.tsv").read_text().splitlines()
    (city / "train.tsv").write_text("\n".join(lines[:ROWS + 1]) + "\n")
    return root


def config(**overrides) -> TrainConfig:
    """Greedy search (epsilon 0), no word dropout: two runs differ only in how they split."""
    return TrainConfig(**{"epochs": 1, "seed": 2, "batch_size": 4, "beam": 4, "epsilon": 0.0,
                          "word_dropout": 0.0, "memory_size": MEMORY_SIZE, "max_minutes": 5.0,
                          **overrides})


def weights(out: Path) -> dict[str, torch.Tensor]:
    return torch.load(out / CHECKPOINT_FILE, weights_only=True)["network"]


@pytest.fixture(scope="module")
def runs(data, tmp_path_factory) -> dict[int, Path]:
    """One epoch on 1 and on 2 workers."""
    outs = {}
    for workers in (1, 2):
        outs[workers] = tmp_path_factory.mktemp(f"w{workers}")
        train_general(data, None, outs[workers], config(), model_config=SMALL, workers=workers)
    return outs


def test_two_workers_take_the_steps_one_worker_takes(data, runs):
    cities, rows, dev = load_cities(data)
    start = GeneralTrainer(cities, rows, dev, {}, [], [], config(), SMALL,
                           "trajectory").parser.network.state_dict()
    one, two = weights(runs[1]), weights(runs[2])
    moved = max(float((one[k] - start[k]).abs().max()) for k in one)
    assert moved > 1e-3  # the epoch did move the weights
    gap = max(float((one[k] - two[k]).abs().max()) for k in one)
    assert gap < 1e-5, gap  # without the summed gradients each worker steps on half a batch


def test_the_checkpoint_gathers_every_workers_memory_and_the_metrics_each_cpu_time(runs):
    state = torch.load(runs[2] / CHECKPOINT_FILE, weights_only=True)
    owners = {int(k) % 2 for k in state["memory"]}
    assert owners == {0, 1} and len(state["worker_rngs"]) == 2
    single = torch.load(runs[1] / CHECKPOINT_FILE, weights_only=True)
    assert sorted(state["memory"]) == sorted(single["memory"])
    metrics = json.loads((runs[2] / "metrics.json").read_text())
    assert len(metrics["worker_cpu_seconds"]) == 2
    assert metrics["train_cpu_seconds"] == pytest.approx(sum(metrics["worker_cpu_seconds"]),
                                                         abs=0.2)
    epoch = metrics["history"][0]  # per city: what ltl-eval --all --split dev would print
    assert set(epoch["dev_cities_planned"]) == set(epoch["dev_cities_edit"]) == {"cambridge"}
    assert epoch["dev_cities_planned"]["cambridge"] == epoch["dev_planned_goal_accuracy"]
    assert metrics["history"][0]["examples"] == json.loads(
        (runs[1] / "metrics.json").read_text())["history"][0]["examples"]


def test_a_resumed_two_worker_run_continues_from_its_checkpoint(data, runs, tmp_path):
    out = tmp_path / "resumed"
    out.mkdir()
    (out / CHECKPOINT_FILE).write_bytes((runs[2] / CHECKPOINT_FILE).read_bytes())
    train_general(data, None, out, config(epochs=2), model_config=SMALL, workers=2,
                  resume=True)
    history = json.loads((out / "metrics.json").read_text())["history"]
    assert [h["epoch"] for h in history] == [1, 2]


def test_the_order_is_shared_and_deals_each_worker_an_equal_share_of_every_batch():
    order = stratified_order(21, 4, np.random.default_rng(0))
    assert sorted(order) == list(range(21))
    for start in range(0, 20, 4):
        batch = order[start:start + 4]
        assert sum(Group(0, 2).owns(i) for i in batch) == 2, batch
    assert order == stratified_order(21, 4, np.random.default_rng(0))


def fail_on_the_second(group: Group) -> None:
    """A worker target: the second raises while the lead waits for it at a collective."""
    if group.rank == 1:
        raise ValueError("row 7 has no trajectory")
    group.sum([1.0])


def hang_on_the_second(group: Group) -> None:
    """A worker target: the second never reaches the collective the lead waits at."""
    if group.rank == 1:
        time.sleep(120)
    group.sum([1.0])


def test_a_failing_worker_ends_the_run_with_its_error_not_a_hang():
    started = time.monotonic()
    with pytest.raises(WorkerError, match="worker 1 failed: ValueError: row 7 has no traj"):
        launch(2, fail_on_the_second)
    with pytest.raises(WorkerError, match="worker 0 failed: .*"):
        launch(2, hang_on_the_second, timeout=3.0)
    assert time.monotonic() - started < 60


def test_the_command_takes_workers_and_says_what_failed_in_one_line(data, tmp_path, capsys):
    assert main(["--data", str(tmp_path / "none"), "--out", str(tmp_path / "m"),
                 "--workers", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ltl-train-general: worker ") and "\n" not in err, err
    with pytest.raises(SystemExit):
        main(["--data", str(data), "--out", str(tmp_path / "m"), "--workers", "3"])
    out = tmp_path / "cli"
    assert main(["--data", str(data), "--out", str(out), "--workers", "2", "--epochs", "1",
                 "--beam", "2", "--keep-epochs"]) == 0
    assert (out / "epochs" / "e1" / "model.safetensors").is_file()
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["dev"]["epoch"] == 1
