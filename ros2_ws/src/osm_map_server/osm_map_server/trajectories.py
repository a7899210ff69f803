"""Trajectory simulation, the paper's Algorithm 2: a start and a goal landmark drawn uniformly
(distinct), k ~ Geometric(p), the k-th shortest simple cell path between their cells, and a
different alternative path (the one annotators are told to avoid) whose landmark sequence
differs, like the paper's own alt_path in paths.json."""
from __future__ import annotations

from dataclasses import dataclass
from itertools import islice
from typing import Iterator

import networkx as nx
import numpy as np

from osm_map_server.environment import Environment

GEOMETRIC_P = 0.2
MAX_K = 40  # cap on k: Yen's algorithm enumerates every shorter path first


@dataclass(frozen=True)
class Trajectory:
    cells: list[int]
    landmarks: list[str]  # names of the landmark cells on the path, in visiting order
    alt_cells: list[int]
    alt_landmarks: list[str]
    start: str  # start landmark name
    goal: str  # goal landmark name
    k: int = 1  # rank of `cells` among the simple paths by length


def landmark_sequence(env: Environment, cells: list[int]) -> list[str]:
    """Landmark names met along a cell path, consecutive repeats collapsed."""
    names: list[str] = []
    for cell in cells:
        name = env.graph.nodes[cell]["landmark"]
        if name is not None and (not names or names[-1] != name):
            names.append(name)
    return names


class _PathRanks:
    """The simple paths between two cells in order of length, enumerated lazily and kept."""

    def __init__(self, graph: nx.Graph, source: int, target: int):
        self._paths: Iterator[list[int]] = nx.shortest_simple_paths(graph, source, target,
                                                                   weight="length")
        self.found: list[list[int]] = []

    def upto(self, k: int) -> list[list[int]]:
        """The first k paths (fewer if the graph has fewer)."""
        if len(self.found) < k:
            self.found.extend(islice(self._paths, k - len(self.found)))
        return self.found[:k]


def simulate(env: Environment, n: int, seed: int, p: float = GEOMETRIC_P,
             max_k: int = MAX_K) -> list[Trajectory]:
    """n trajectories, reproducible from seed."""
    if len(env.landmarks) < 2:
        raise ValueError("trajectory simulation needs at least two landmarks")
    rng = np.random.default_rng(seed)
    ranks: dict[tuple[int, int], _PathRanks] = {}
    out = []
    for _ in range(n):
        start, goal = (env.landmarks[i] for i in rng.choice(len(env.landmarks), 2,
                                                            replace=False))
        paths = ranks.setdefault((start.cell, goal.cell),
                                 _PathRanks(env.graph, start.cell, goal.cell))
        candidates = paths.upto(min(int(rng.geometric(p)), max_k))
        k = len(candidates)
        cells = candidates[-1]
        alt_cells = alternative_path(env, cells, rng)
        out.append(Trajectory(cells, landmark_sequence(env, cells), alt_cells,
                              landmark_sequence(env, alt_cells), start.name, goal.name, k))
    return out


def alternative_path(env: Environment, cells: list[int], rng: np.random.Generator) -> list[int]:
    """A path between the same two cells whose landmark sequence differs, so the two can be
    told apart in words: the shortest one avoiding the landmarks the path passes, or, for a
    path that passes none, the shortest detour through another landmark (picked at random).
    Returns `cells` itself only when no such path exists."""
    source, target = cells[0], cells[-1]
    passed = {env.landmark(name).cell for name in landmark_sequence(env, cells)} - {source,
                                                                                  target}
    if passed:
        try:
            return nx.shortest_path(env.graph.subgraph(set(env.graph) - passed), source,
                                    target, weight="length")
        except nx.NetworkXNoPath:
            pass
    others = [lm.cell for lm in env.landmarks if lm.cell not in (source, target, *passed)]
    for via in rng.permutation(others):
        try:
            first = nx.shortest_path(env.graph.subgraph(set(env.graph) - {target}), source,
                                     int(via), weight="length")
            rest = env.graph.subgraph(set(env.graph) - set(first[:-1]))
            return first + nx.shortest_path(rest, int(via), target, weight="length")[1:]
        except nx.NetworkXNoPath:
            continue
    return cells


def landmark_route(env: Environment, landmarks: list[str], avoid_others: bool = True
                   ) -> list[int]:
    """Shortest cell path visiting the landmarks (names, aliases or propositions) in order;
    with avoid_others, through no other landmark's cell, so its landmark sequence is exactly
    the one given. Raises KeyError for an unknown landmark, ValueError when no path exists."""
    stops = [env.landmark(key) for key in landmarks]
    if len(stops) < 2:
        raise ValueError("a route needs at least two landmarks")
    landmark_cells = {lm.cell for lm in env.landmarks} if avoid_others else set()
    cells = [stops[0].cell]
    for a, b in zip(stops, stops[1:]):
        legal = env.graph.subgraph(set(env.graph) - (landmark_cells - {a.cell, b.cell}))
        try:
            cells += nx.shortest_path(legal, a.cell, b.cell, weight="length")[1:]
        except nx.NetworkXNoPath:
            raise ValueError(f"no path from {a.name} to {b.name} in {env.name!r}"
                             + (" that avoids every other landmark" if avoid_others else ""))
    return cells
