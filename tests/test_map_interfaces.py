"""The /map/graph JSON: a lossless round trip, and clear errors for malformed payloads."""
from __future__ import annotations

import json

import networkx as nx
import pytest

from osm_map_server.environment import MapError, load_environment
from osm_map_server.interfaces import (GRAPH_KEYS, PayloadError, check_keys,
                                       environment_from_json, environment_to_json)
from ros_graph import shared_data


@pytest.fixture(scope="module")
def helsinki():
    return load_environment("helsinki")


@pytest.fixture(scope="module")
def payload(helsinki):
    return json.loads(environment_to_json(helsinki))


def test_round_trip_keeps_everything(helsinki) -> None:
    back = environment_from_json(environment_to_json(helsinki))
    assert back.name == helsinki.name and back.origin == helsinki.origin
    assert back.landmarks == helsinki.landmarks
    assert back.home_cell == helsinki.home_cell
    assert back.region == helsinki.region and back.source == helsinki.source
    assert nx.utils.graphs_equal(back.graph, helsinki.graph)  # nodes, edges and attributes
    assert back.cell_at(60.1700, 24.9440) == helsinki.cell_at(60.1700, 24.9440)


def test_round_trip_of_a_paper_city_keeps_source_ids() -> None:
    shared_data("rss2020-osm", "cambridge", "landmarks.json")
    env = load_environment("cambridge")
    back = environment_from_json(environment_to_json(env))
    assert [lm.source_id for lm in back.landmarks] == list(range(len(env.landmarks)))
    assert back.landmark(3) == env.landmark(3)


def test_documented_keys_are_present(payload) -> None:
    assert set(GRAPH_KEYS) <= set(payload)
    cell = payload["cells"][payload["landmarks"][0]["cell"]]
    assert cell["landmark"] == payload["landmarks"][0]["name"]
    assert cell["props"] == [payload["landmarks"][0]["proposition"]]
    assert len(cell["polygon"]) >= 3 and len(payload["region"]) == 4


@pytest.mark.parametrize("mutate, message", [
    (lambda p: p.pop("cells"), "missing key 'cells'"),
    (lambda p: p.update(schema="other@9"), "schema 'other@9'"),
    (lambda p: p.update(home_cell="0"), "'home_cell' must be int"),
    (lambda p: p.update(home_cell=10**6), "home_cell 1000000 is not a cell"),
    (lambda p: p["origin"].pop("lat"), "origin: missing key 'lat'"),
    (lambda p: p["cells"][3].update(id=4), "cell at index 3 has id 4"),
    (lambda p: p["cells"][3].update(enu=[1.0]), "cell 3 enu must be a pair"),
    (lambda p: p["cells"][2].pop("props"), "cell 2: missing key 'props'"),
    (lambda p: p["edges"].append([0, 99999, 1.0]), "edge must be"),
    (lambda p: p["edges"].append([0, True, 1.0]), "edge must be"),
    (lambda p: p["landmarks"][0].update(cell=p["landmarks"][1]["cell"]), "which is not its cell"),
    (lambda p: p["landmarks"][0].update(aliases="x"), "'aliases' must be list"),
])
def test_malformed_payloads_are_rejected(payload, mutate, message) -> None:
    broken = json.loads(json.dumps(payload))
    mutate(broken)
    with pytest.raises(MapError, match=message):
        environment_from_json(json.dumps(broken))


def test_not_json_or_not_an_object() -> None:
    with pytest.raises(MapError, match="not JSON"):
        environment_from_json("{")
    with pytest.raises(MapError, match="expected a JSON object, got list"):
        environment_from_json("[1, 2]")


def test_check_keys_is_generic() -> None:
    spec = {"id": str, "cost": float, "error": (str, type(None)), "n": int}
    ok = {"id": "a", "cost": 3, "error": None, "n": 2, "extra": []}
    assert check_keys(ok, spec, "plan result") is ok
    for bad, message in [({**ok, "n": True}, "'n' must be int, got bool"),
                         ({**ok, "cost": "3"}, "'cost' must be float"),
                         ({**ok, "error": 5}, "'error' must be str or null"),
                         ({k: v for k, v in ok.items() if k != "id"}, "missing key 'id'"),
                         ("text", "expected a JSON object")]:
        with pytest.raises(PayloadError, match=f"plan result: .*{message}"):
            check_keys(bad, spec, "plan result")
    assert issubclass(PayloadError, ValueError)
