"""The evaluation harness: evaluate() on a real city map, and ltl-eval end to end."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from ltl_parser_node.baseline import TrainConfig, save, train
from ltl_parser_node.data import Example, load_city, load_city_dir
from ltl_parser_node.evaluate import (PAPER_CITIES, PAPER_TABLE_IV, city_environment, evaluate,
                                      format_table_iv, goal_named)
from ltl_parser_node.model import Candidate
from ltl_planner_node.planner import plan
from ros_graph import shared_data

BIN = Path(sys.executable).parent
ROWS = 30


class ScriptedParser:
    """Answers each utterance with the candidates it was given (or raises for unknown text)."""

    def __init__(self, answers: dict[str, list[str]]):
        self.answers = answers

    def parse(self, utterance: str) -> list[Candidate]:
        return [Candidate(p, -float(i)) for i, p in enumerate(self.answers[utterance])]


@pytest.fixture(scope="module")
def austin():
    city = load_city_dir(shared_data("rss2020-osm", "austin"))
    return city, city_environment(city.landmarks_path)


def _prop(env, landmark_id: int) -> str:
    return next(lm.proposition for lm in env.landmarks if lm.source_id == landmark_id)


def test_scores_plans_against_trajectories_and_counts_failures(austin):
    city, env = austin
    examples = [Example("right goal", (0, 7), None, "a"), Example("wrong goal", (0, 7), None, "b"),
                Example("parser raises", (0, 7), None, "c"),
                Example("unknown landmark", (0, 7), None, "d"),
                Example("no candidates", (0, 7), None, "e")]
    parser = ScriptedParser({"right goal": [f"{_prop(env, 7)} F"],
                             "wrong goal": [f"{_prop(env, 5)} F"],
                             "unknown landmark": ["at_no_such_place F", f"{_prop(env, 7)} F"],
                             "no candidates": []})
    result = evaluate(parser, city, examples, env)
    assert (result["n"], result["failures"]) == (5, 3)
    assert (result["parse_failures"], result["plan_failures"], result["fallbacks"]) == (2, 1, 0)
    assert result["goal_accuracy"] == pytest.approx(1 / 5)
    start = next(lm.cell for lm in env.landmarks if lm.source_id == 0)
    shortest = plan(env.graph, f"{_prop(env, 7)} F", start).landmarks
    assert shortest[0] == "The Varsity Pizza" and shortest[-1] == "Circle with Towers"

    with_fallback = evaluate(parser, city, examples, env, fallback=True, rows=True)
    assert (with_fallback["failures"], with_fallback["fallbacks"]) == (2, 1)
    assert with_fallback["goal_accuracy"] == pytest.approx(2 / 5)
    rows = with_fallback["rows"]
    assert [r["goal_correct"] for r in rows] == [True, False, False, True, False]
    assert rows[0]["predicted"] == shortest and rows[0]["error"] is None
    assert rows[0]["truth"] == ["The Varsity Pizza", "Circle with Towers"]
    assert rows[2]["error"].startswith("parse:") and rows[4]["error"] == "parse: no candidate"
    assert rows[3]["postfix"] == f"{_prop(env, 7)} F"
    plan_error = evaluate(parser, city, examples[3:4], env, rows=True)["rows"][0]
    assert plan_error["error"].startswith("plan:") and "at_no_such_place" in plan_error["error"]


def test_goal_named_tells_which_rows_name_their_goal(austin):
    city, env = austin
    examples = [Example("From The Varsity Pizza fly to the circle with towrs", (0, 7), None, "a"),
                Example("go to the right then to the left", (0, 7), None, "a"),
                Example("start at Circle with Towers, end at the varsity pizza", (7, 0), None, "b"),
                Example("from the varsity pizza go up", (0, 7), None, "c")]
    assert goal_named(env, examples) == [True, False, True, False]
    parser = ScriptedParser({ex.utterance: [f"{_prop(env, 7)} F"] for ex in examples})
    assert evaluate(parser, city, examples, env)["goal_named"] == pytest.approx(0.5)


def test_trajectories_off_the_map_are_a_clear_error(austin):
    city, env = austin
    with pytest.raises(ValueError, match="lacks landmark"):
        evaluate(ScriptedParser({}), city, [Example("x", (0, 99), None, "a")], env)


def test_table_iv_shape_puts_the_paper_rows_beside_ours():
    ours = {c: {"goal_accuracy": 0.5, "edit_distance": 2.0, "goal_named": 0.75}
            for c in PAPER_CITIES[:2]}
    ours["boston"] = {"city": "boston", "error": "no model"}
    table = format_table_iv(ours, "baseline").splitlines()
    assert table[0].split() == ["Austin", "Ann", "Arbor", "Boston", "Avg", "ED"]
    assert table[1].split()[:7] == ["ours:", "baseline", "50.0", "50.0", "-", "50.0", "2.00"]
    assert table[1].endswith("(over the 2 scored of 3 cities)")
    assert table[2].split() == ["goal", "named", "in", "text", "75.0", "75.0", "-", "75.0"]
    assert table[4].split()[2:] == ["66.7", "78.4", "60.3", "68.5", "3.28"]
    assert PAPER_TABLE_IV["model"]["accuracy"][PAPER_CITIES.index("new-haven")] == 88.5


@pytest.fixture(scope="module")
def small_city(tmp_path_factory):
    """The first rows of a real city's train.tsv, written to a temporary file."""
    source = shared_data("rss2020-osm", "austin")
    folder = tmp_path_factory.mktemp("austin-small")
    lines = (source / "train.tsv").read_text(encoding="utf-8").splitlines()
    (folder / "train.tsv").write_text("\n".join(lines[:ROWS + 1] + ["austin\tbroken line"]) + "\n")
    return source / "landmarks.json", folder / "train.tsv"


def run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / argv[0]), *argv[1:]], capture_output=True, text=True,
                          timeout=300)


def test_ltl_eval_end_to_end_on_a_small_file(small_city, tmp_path):
    landmarks, tsv = small_city
    trained = run("ltl-baseline", "--landmarks", str(landmarks), "--tsv", str(tsv),
                  "--out", str(tmp_path / "model"), "--seed", "0", "--epochs", "5")
    assert trained.returncode == 0, trained.stderr
    out = tmp_path / "scores.json"
    done = run("ltl-eval", "--landmarks", str(landmarks), "--tsv", str(tsv),
               "--model", str(tmp_path / "model"), "--json", str(out))
    assert done.returncode == 0, done.stderr
    scores = json.loads(out.read_text())
    assert {"n", "goal_accuracy", "edit_distance", "precision", "recall",
            "failures"} <= set(scores)
    assert scores["n"] == ROWS and scores["malformed"] == 1
    assert 0.0 <= scores["goal_accuracy"] <= 1.0 and scores["failures"] == 0
    assert "goal-state accuracy" in done.stdout
    dev = run("ltl-eval", "--landmarks", str(landmarks), "--tsv", str(tsv), "--model",
              str(tmp_path / "model"), "--split", "dev", "--json", str(out))
    assert dev.returncode == 0, dev.stderr
    city = load_city(landmarks, tsv)
    assert 0 < json.loads(out.read_text())["n"] < ROWS == len(city.examples)
    reference = run("ltl-eval", "--landmarks", str(landmarks), "--tsv", str(tsv),
                    "--last-mention", "--json", str(out))
    assert reference.returncode == 0, reference.stderr
    assert json.loads(out.read_text())["model"] == "last-mention"


def test_ltl_eval_without_a_baseline_for_the_city_says_how_to_train_one(small_city, tmp_path):
    landmarks, tsv = small_city
    renamed = json.loads(landmarks.read_text()) | {"city": "atlantis"}
    (tmp_path / "landmarks.json").write_text(json.dumps(renamed))
    done = run("ltl-eval", "--landmarks", str(tmp_path / "landmarks.json"), "--tsv", str(tsv),
               "--baseline")
    assert done.returncode == 2
    assert "no baseline for city 'atlantis'" in done.stderr and "ltl-baseline" in done.stderr
    usage = run("ltl-eval", "--tsv", str(tsv), "--baseline")
    assert usage.returncode == 2 and "--landmarks" in usage.stderr


def test_ltl_eval_all_scores_each_city_folder_and_marks_missing_models(small_city, tmp_path):
    landmarks, tsv = small_city
    data, models = tmp_path / "data", tmp_path / "models"
    for city in ("austin", "atlantis"):
        (data / city).mkdir(parents=True)
        (data / city / "landmarks.json").write_text(landmarks.read_text())
        (data / city / "train.tsv").write_text(tsv.read_text())
    city = load_city(landmarks, tsv)
    parser, metrics = train(city, city.examples, [], TrainConfig(epochs=3))
    save(parser, metrics, models / "austin")
    out = tmp_path / "all.json"
    done = run("ltl-eval", "--all", str(data), "--model", str(models), "--split", "dev",
               "--json", str(out))
    assert done.returncode == 0, done.stderr
    table = done.stdout.splitlines()
    assert any(line.startswith("atlantis") and "not scored" in line for line in table)
    assert any(line.split()[:2] == ["paper:", "baseline"] for line in table)
    scores = json.loads(out.read_text())
    assert scores["cities"]["austin"]["n"] > 0 and "error" not in scores["cities"]["austin"]
    assert scores["average"]["cities"] == 1 and "error" in scores["cities"]["atlantis"]
