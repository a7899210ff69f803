"""The paper's data format: loading, malformed lines, and the split by trajectory."""
import json
import logging

import pytest

from ltl_parser_node.data import (Example, load_city, load_city_dir, split_by_trajectory)
from ros_graph import shared_data

HEADER = "map_name\tutterance\ttrajectory\tpath_names\tpath_idxs"
LANDMARKS = {"city": "toy", "map_name": "toyville", "landmarks": [
    {"id": 0, "name": "Red Barn", "lat": 42.0, "lon": -71.0},
    {"id": 1, "name": "Blue Tower", "lat": 42.001, "lon": -71.0},
    {"id": 2, "name": "Green Park", "lat": 42.0, "lon": -71.001},
]}
PATHS = {"path_0.png": {"start": 0, "end": 2, "path": [0, 2], "alt_path": [0, 1, 2]},
         "path_1.png": {"start": 1, "end": 0, "path": [1, 2, 0], "alt_path": [1, 0]}}


def write_city(tmp_path, rows, paths=PATHS):
    (tmp_path / "landmarks.json").write_text(json.dumps(LANDMARKS))
    (tmp_path / "train.tsv").write_text("\n".join([HEADER, *rows]) + "\n")
    if paths is not None:
        (tmp_path / "paths.json").write_text(json.dumps(paths))
    return tmp_path


def test_rows_become_examples_with_trajectory_and_alt_path(tmp_path):
    city = load_city_dir(write_city(tmp_path, [
        "toyville\tGo from the barn to the park.\tRed Barn|Green Park\t0|2\tpath_0.png",
        "toyville\tTower, park, then barn.\tBlue Tower|Green Park|Red Barn\t1|2|0\tpath_1.png",
        "toyville\tUnshown picture.\tBlue Tower|Red Barn\t1|0\tpath_9.png",
    ]))
    assert (city.city, city.map_name, city.malformed) == ("toy", "toyville", 0)
    assert city.examples == [
        Example("Go from the barn to the park.", (0, 2), (0, 1, 2), "path_0.png"),
        Example("Tower, park, then barn.", (1, 2, 0), (1, 0), "path_1.png"),
        Example("Unshown picture.", (1, 0), None, "path_9.png"),
    ]
    assert city.landmark_names((1, 2, 0)) == ["Blue Tower", "Green Park", "Red Barn"]


def test_malformed_lines_are_counted_and_reported_not_fatal(tmp_path, caplog):
    rows = [
        "toyville\tGood one.\tRed Barn|Green Park\t0|2\tpath_0.png",
        "toyville\tToo few columns\tRed Barn|Green Park\t0|2",
        "toyville\tIds not numbers.\tRed Barn|Green Park\t0|x\tpath_0.png",
        "toyville\tUnknown id.\tRed Barn|Nowhere\t0|7\tpath_0.png",
        "toyville\tNames disagree with ids.\tGreen Park|Red Barn\t0|2\tpath_0.png",
        "toyville\t \tRed Barn|Green Park\t0|2\tpath_0.png",
        "toyville\tExtra column.\tRed Barn|Green Park\t0|2\tpath_0.png\textra",
        "",
    ]
    with caplog.at_level(logging.WARNING, logger="ltl_parser_node.data"):
        city = load_city_dir(write_city(tmp_path, rows))
    assert [ex.utterance for ex in city.examples] == ["Good one."]
    assert city.malformed == 6
    assert "6 malformed" in caplog.text and "train.tsv:3" in caplog.text


def test_alt_path_only_when_paths_json_describes_the_same_trajectory(tmp_path):
    paths = {"path_0.png": {"start": 0, "end": 2, "path": [0, 1, 2], "alt_path": [0, 2]}}
    city = load_city_dir(write_city(tmp_path, [
        "toyville\tBarn to park.\tRed Barn|Green Park\t0|2\tpath_0.png"], paths=paths))
    assert city.examples[0].alt_trajectory is None
    city = load_city_dir(write_city(tmp_path, [
        "toyville\tBarn to park.\tRed Barn|Green Park\t0|2\tpath_0.png"], paths=None))
    assert city.examples[0].alt_trajectory is None


def test_bad_files_raise_one_clear_error(tmp_path):
    write_city(tmp_path, [])
    (tmp_path / "bad.tsv").write_text("utterance\ttrajectory\n")
    with pytest.raises(ValueError, match="header"):
        load_city(tmp_path / "landmarks.json", tmp_path / "bad.tsv")
    with pytest.raises(ValueError, match="cannot read"):
        load_city(tmp_path / "missing.json", tmp_path / "train.tsv")
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_city(tmp_path / "broken.json", tmp_path / "train.tsv")


def _examples(n_paths: int, per_path: int = 3) -> list[Example]:
    return [Example(f"u{p}-{k}", (p % 5, (p + 1) % 5), None, f"path_{p}.png")
            for p in range(n_paths) for k in range(per_path)]


def test_split_is_by_trajectory_and_deterministic():
    examples = _examples(50)
    train, dev = split_by_trajectory(examples, dev_fraction=0.2, seed=0)
    assert split_by_trajectory(examples, dev_fraction=0.2, seed=0) == (train, dev)
    assert {e.path_key for e in train}.isdisjoint({e.path_key for e in dev})
    assert len({e.path_key for e in dev}) == 10 and len(train) + len(dev) == len(examples)
    assert sorted(train + dev, key=examples.index) == examples
    assert split_by_trajectory(examples, seed=1)[1] != dev
    assert split_by_trajectory(examples, dev_fraction=0.0) == (examples, [])


def test_split_keeps_both_parts_non_empty_on_tiny_inputs():
    train, dev = split_by_trajectory(_examples(2), dev_fraction=0.9)
    assert len({e.path_key for e in train}) == len({e.path_key for e in dev}) == 1
    with pytest.raises(ValueError):
        split_by_trajectory(_examples(2), dev_fraction=1.0)


def test_real_city_loads_cleanly():
    city = load_city_dir(shared_data("rss2020-osm", "cambridge"))
    assert city.map_name == "mit" and city.malformed == 0 and len(city.examples) > 1000
    assert all(ex.alt_trajectory for ex in city.examples)
    train, dev = split_by_trajectory(city.examples)
    assert {e.path_key for e in train}.isdisjoint({e.path_key for e in dev})
