"""The no-LTL baseline: a tiny training run learns, saves safely, loads, and parses."""
import json
from pathlib import Path

import pytest

from ltl_parser_node.baseline import (BaselineParser, LastMentionParser, TrainConfig, save,
                                      train)
from ltl_parser_node.data import CityData, Example
from ltl_parser_node.evaluate import EvaluationError, load_any_parser
from ltl_parser_node.model import Candidate

LANDMARKS = [{"id": 0, "name": "Red Barn", "lat": 42.0, "lon": -71.0},
             {"id": 1, "name": "Blue Tower", "lat": 42.001, "lon": -71.0},
             {"id": 2, "name": "Green Park", "lat": 42.0, "lon": -71.001}]
PHRASES = ["go to the {}", "end at the {}", "fly over and stop at the {}", "your goal is the {}"]
NAMES = {0: "red barn", 1: "blue tower", 2: "green park"}


def toy_city() -> CityData:
    """Every goal described four ways, starting from another landmark."""
    examples = [Example(f"start at the {NAMES[start]} and {phrase.format(NAMES[goal])}",
                        (start, goal), None, f"path_{start}{goal}.png")
                for start in NAMES for goal in NAMES if start != goal for phrase in PHRASES]
    return CityData("toy", "toyville", LANDMARKS, examples, 0, Path("landmarks.json"))


@pytest.fixture(scope="module")
def trained():
    city = toy_city()
    return train(city, city.examples, city.examples[:6],
                 TrainConfig(epochs=60, hidden=16, batch_size=8, learning_rate=1e-2, seed=1))


def test_tiny_training_run_lowers_the_loss_and_learns_the_goals(trained):
    parser, metrics = trained
    assert metrics["final_loss"] < metrics["first_epoch_loss"] / 2
    assert metrics["train_goal_accuracy"] == 1.0 > metrics["chance_goal_accuracy"]
    best = parser.parse("start at the red barn and end at the green park")[0]
    assert best.postfix == "at_green_park F"


def test_parse_follows_the_parser_protocol(trained):
    parser, _ = trained
    candidates = parser.parse("start at the blue tower and go to the red barn", beam=3)
    assert [type(c) for c in candidates] == [Candidate] * 3
    assert [c.score for c in candidates] == sorted((c.score for c in candidates), reverse=True)
    assert {c.postfix for c in candidates} == {"at_red_barn F", "at_blue_tower F",
                                               "at_green_park F"}
    unknown = parser.parse("zorblax quux frobnicate")  # only unknown words: still an answer
    assert len(unknown) == 3 and all(c.score <= 0 for c in unknown)
    with pytest.raises(ValueError, match="empty"):
        parser.parse("   ")


def test_saved_baseline_loads_without_code_and_gives_the_same_parses(trained, tmp_path):
    parser, metrics = trained
    save(parser, metrics, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json", "metrics.json",
                                                          "model.safetensors", "vocab.json"]
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["kind"] == "baseline" and config["city"] == "toy"
    loaded = load_any_parser(tmp_path)
    assert isinstance(loaded, BaselineParser)
    text = "start at the green park and your goal is the blue tower"
    assert [c.postfix for c in loaded.parse(text)] == [c.postfix for c in parser.parse(text)]
    assert [c.score for c in loaded.parse(text)] == pytest.approx(
        [c.score for c in parser.parse(text)], abs=1e-5)


def test_unknown_model_kinds_and_folders_give_a_clear_error(tmp_path):
    with pytest.raises(EvaluationError, match="no readable model config"):
        load_any_parser(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"kind": "magic"}))
    with pytest.raises(EvaluationError, match="unknown model kind 'magic'"):
        load_any_parser(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"kind": "seq2seq"}))
    with pytest.raises(ValueError, match="not 'baseline'"):
        BaselineParser.load(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"kind": "baseline", "hidden": 4,
                                                      "landmarks": LANDMARKS}))
    (tmp_path / "vocab.json").write_text('["<unk>"]')
    (tmp_path / "model.safetensors").write_bytes(b"not safetensors")
    with pytest.raises(ValueError, match="cannot load the baseline"):
        load_any_parser(tmp_path)


def test_last_mention_reference_takes_the_landmark_named_last():
    reference = LastMentionParser(LANDMARKS)
    candidates = reference.parse("Start at the Green Park, pass the red barn, stop at Blue Towr")
    assert [c.postfix for c in candidates] == ["at_blue_tower F", "at_red_barn F",
                                               "at_green_park F"]
    assert [c.postfix for c in reference.parse("the barn then the tower then the barn")] == [
        "at_red_barn F", "at_blue_tower F"]
    assert reference.parse("fly north for a while") == []
