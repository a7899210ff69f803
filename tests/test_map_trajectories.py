"""Trajectory simulation (paper Algorithm 2) and landmark routes on real environments."""
from __future__ import annotations

import statistics

import networkx as nx
import pytest

from osm_map_server.environment import load_environment
from osm_map_server.trajectories import landmark_route, landmark_sequence, simulate
from ros_graph import shared_data


@pytest.fixture(scope="module")
def helsinki():
    return load_environment("helsinki")


@pytest.fixture(scope="module")
def sample(helsinki):
    return simulate(helsinki, 150, seed=3)


def test_trajectories_are_paths_between_distinct_landmarks(helsinki, sample) -> None:
    for t in sample:
        assert t.start != t.goal
        for cells, names in ((t.cells, t.landmarks), (t.alt_cells, t.alt_landmarks)):
            assert nx.is_simple_path(helsinki.graph, cells)
            assert cells[0] == helsinki.landmark(t.start).cell
            assert cells[-1] == helsinki.landmark(t.goal).cell
            assert names == landmark_sequence(helsinki, cells)
            assert names[0] == t.start and names[-1] == t.goal
        assert t.alt_landmarks != t.landmarks  # the alternative is told apart in words


def test_sample_statistics(helsinki, sample) -> None:
    lengths = [len(t.cells) for t in sample]
    assert statistics.pstdev(lengths) > 1.0 and len(set(lengths)) >= 5
    assert {name for t in sample for name in t.landmarks} == {lm.name for lm in helsinki.landmarks}
    ks = [t.k for t in sample]
    assert ks.count(1) > len(ks) * 0.1 and max(ks) >= 5  # geometric: mostly small, long tail
    assert any(len(t.landmarks) > 2 for t in sample)  # some pass landmarks on the way
    starts = {t.start for t in sample}
    assert len(starts) >= len(helsinki.landmarks) - 2


def test_k_orders_paths_by_length(helsinki, sample) -> None:
    """A k-th shortest path is never shorter than the shortest one."""
    for t in sample[:30]:
        best = nx.shortest_path_length(helsinki.graph, t.cells[0], t.cells[-1], weight="length")
        length = nx.path_weight(helsinki.graph, t.cells, "length")
        assert length >= best - 1e-9
        if t.k == 1:
            assert length == pytest.approx(best)


def test_simulation_is_deterministic(helsinki, sample) -> None:
    assert simulate(helsinki, 150, seed=3) == sample
    assert simulate(helsinki, 150, seed=4) != sample


def test_paper_city_sample_covers_every_landmark() -> None:
    shared_data("rss2020-osm", "providence", "landmarks.json")
    env = load_environment("providence")
    trajectories = simulate(env, 60, seed=0)
    assert {n for t in trajectories for n in t.landmarks} == {lm.name for lm in env.landmarks}


def test_landmark_route_visits_exactly_the_given_landmarks(helsinki) -> None:
    stops = ["Helsinki Central Railway Station", "Ateneum", "Finnish National Theatre"]
    cells = landmark_route(helsinki, stops)
    assert landmark_sequence(helsinki, cells) == stops
    assert all(helsinki.graph.has_edge(a, b) for a, b in zip(cells, cells[1:]))
    with pytest.raises(KeyError):
        landmark_route(helsinki, ["Ateneum", "Big Ben"])
    with pytest.raises(ValueError):
        landmark_route(helsinki, ["Ateneum"])
