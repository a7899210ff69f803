"""The product planner: known optimal answers on hand-made graphs, the paper's formulas on a real
map, errors that say why, and a seeded randomised check against brute force and an explicit
product built independently of the search."""
from __future__ import annotations

import itertools
import math
import random

import networkx as nx
import pytest

from ltl_planner_node import ltl
from ltl_planner_node.planner import (Plan, PlanningError, avoided, has_next, plan, plan_ends,
                                      required, trace)
from ros_graph import shared_data


def labelled_graph(edges: list[tuple[int, int, float]], landmarks: dict[int, str],
                   directed: bool = False) -> nx.Graph:
    """A graph with the map contract's attributes: landmark cells get `at_<name>`."""
    graph = nx.DiGraph() if directed else nx.Graph()
    for u, v, length in edges:
        graph.add_edge(u, v, length=float(length))
    for cell in graph:
        name = landmarks.get(cell)
        graph.nodes[cell].update(props=frozenset({ltl.proposition(name)}) if name else frozenset(),
                                 landmark=name)
    return graph


@pytest.fixture
def loop() -> nx.Graph:
    """0 -1- 1(A) -1- 2 -1- 3(B) on top, 0 -1- 4 -2- 5(C) -2- 6 -1- 3 below: a ring of 7 cells."""
    return labelled_graph([(0, 1, 1), (1, 2, 1), (2, 3, 1), (0, 4, 1), (4, 5, 2), (5, 6, 2),
                           (6, 3, 1)], {1: "A", 3: "B", 5: "C"})


def check(graph: nx.Graph, postfix: str, start: int, cells: list[int], cost: float) -> Plan:
    found = plan(graph, postfix, start)
    assert (found.cells, found.cost) == (cells, pytest.approx(cost))
    assert ltl.accepts(ltl.parse_postfix(postfix), trace(graph, found.cells))
    return found


# --------------------------------------------------------------------------- known answers

def test_reach_takes_the_shortest_way(loop):
    found = check(loop, "at_b F", 0, [0, 1, 2, 3], 3)
    assert found.landmarks == ["A", "B"] and found.propositions == ["at_a", "at_b"]
    assert found.formula == ("F", "at_b")


def test_avoid_takes_the_long_way_round(loop):
    check(loop, "at_b F at_a ! G &", 0, [0, 4, 5, 6, 3], 6)


def test_ordered_sequences_follow_the_order(loop):
    check(loop, "at_c at_b F & F", 0, [0, 4, 5, 6, 3], 6)
    check(loop, "at_b at_c F & F", 0, [0, 1, 2, 3, 6, 5], 6)
    check(loop, "at_a at_c at_b F & F & F", 0, [0, 1, 0, 4, 5, 6, 3], 8)


def test_until_keeps_its_condition_until_the_goal(loop):
    check(loop, "at_a ! at_b U", 0, [0, 4, 5, 6, 3], 6)  # !A U B: never A before B
    check(loop, "at_a ! at_b U", 2, [2, 3], 1)
    check(loop, "at_a at_b F U", 0, [0, 1, 2, 3], 3)  # A U F B: F B holds at once


def test_disjunction_takes_the_cheaper_side(loop):
    check(loop, "at_b F at_c F | at_a ! G &", 0, [0, 4, 5], 3)
    check(loop, "at_b F at_c F |", 2, [2, 3], 1)


def test_next_constrains_the_second_state(loop):
    check(loop, "at_a X", 0, [0, 1], 1)
    check(loop, "at_a ! X at_b F &", 0, [0, 0, 1, 2, 3], 3)  # not A next: hover first, then B
    check(loop, "at_b X X X", 0, [0, 1, 2, 3], 3)


def test_hovering_is_a_repeated_state_only_when_next_needs_it(loop):
    check(loop, "at_a at_a X &", 1, [1, 1], 0)
    check(loop, "at_a at_a X X &", 1, [1, 1, 1], 0)
    assert not has_next(ltl.parse_postfix("at_a F at_b ! G &"))
    assert plan(loop, "at_a F", 1).cells == [1]  # the start's label is the first state


def test_start_already_satisfying_is_a_plan_of_one_cell(loop):
    found = check(loop, "at_b at_c ! G &", 3, [3], 0)
    assert found.landmarks == ["B"]


def test_landmarks_collapse_consecutive_repeats(loop):
    assert plan(loop, "at_a at_a X & at_b F &", 1).landmarks == ["A", "B"]


def test_ties_break_the_same_way_every_time():
    square = labelled_graph([(0, 1, 1), (1, 3, 1), (0, 2, 1), (2, 3, 1)], {3: "Goal"})
    assert {tuple(plan(square, "at_goal F", 0).cells) for _ in range(5)} == {(0, 1, 3)}
    assert plan(nx.relabel_nodes(square, {1: 2, 2: 1}), "at_goal F", 0).cells == [0, 1, 3]


# --------------------------------------------------------------------------- the paper's formulas

@pytest.fixture(scope="module")
def cambridge():
    shared_data("rss2020-osm", "cambridge", "landmarks.json")
    from osm_map_server.environment import load_environment
    return load_environment("cambridge")


def test_paper_example_from_the_design(cambridge):
    env, graph = cambridge, cambridge.graph
    start = env.landmark("MIT Museum").cell
    task = "at_mit_museum at_middlesex_lounge F & at_bytes ! G &"
    found = plan(graph, task, start)
    assert found.cells[0] == start and found.landmarks[0] == "MIT Museum"
    assert found.landmarks[-1] == "Middlesex Lounge" and "Bytes" not in found.landmarks
    assert ltl.accepts(ltl.parse_postfix(task), trace(graph, found.cells))


@pytest.mark.parametrize("goal,avoid", [("Toscanini's", "Central Square"),
                                        ("Edgerton House", "Clark Building"),
                                        ("Desi Dhaba", "The Asgard")])
def test_paper_patterns_match_shortest_paths(cambridge, goal, avoid):
    """F goal is the shortest path; F goal & G !avoid the shortest path without avoid's cell;
    !avoid U goal the same; F(avoid & F goal) the shortest tour through both."""
    graph, home = cambridge.graph, cambridge.home_cell
    g, a = cambridge.landmark(goal), cambridge.landmark(avoid)
    shortest = nx.shortest_path_length(graph, home, g.cell, weight="length")
    assert plan(graph, f"{g.proposition} F", home).cost == pytest.approx(shortest)
    without = graph.subgraph(set(graph) - {a.cell})
    detour = nx.shortest_path_length(without, home, g.cell, weight="length")
    for task in (f"{g.proposition} F {a.proposition} ! G &",
                 f"{a.proposition} ! {g.proposition} U"):
        found = plan(graph, task, home)
        assert found.cost == pytest.approx(detour) and a.cell not in found.cells
    tour = (nx.shortest_path_length(graph, home, a.cell, weight="length")
            + nx.shortest_path_length(graph, a.cell, g.cell, weight="length"))
    found = plan(graph, f"{a.proposition} {g.proposition} F & F", home)
    assert found.cost == pytest.approx(tour)
    assert found.landmarks.index(avoid) < len(found.landmarks) - 1 and found.landmarks[-1] == goal


# --------------------------------------------------------------------------- errors that say why

@pytest.mark.parametrize("task,start,reason", [
    ("at_a &", 0, "malformed formula: operator & needs two operands"),
    ("", 0, "malformed formula: empty formula"),
    ("at_zzz F", 0, "unknown proposition(s) at_zzz: not in the map (the map has at_a, at_b, at_c)"),
    ("at_a F at_a ! G &", 0, "unsatisfiable: no sequence of this map's cells satisfies it"),
    ("at_a at_b &", 0, "unsatisfiable"),
    ("at_b F at_a ! G &", 1, "the start, cell 1 (A), is at_a, which the task avoids"),
    ("at_a at_b F &", 0, "no trace that starts at cell 0 satisfies at_a & F at_b"),
    ("at_b F at_a ! G & at_c ! G &", 0,
     "at_b is never reachable from cell 0 without entering at_a or at_c"),
    ("at_b X X", 0, "no path in the map from cell 0 satisfies X X at_b"),
    ("at_b F", 7, "start cell 7 is not a cell of the map graph"),
])
def test_no_plan_says_why(loop, task, start, reason):
    with pytest.raises(PlanningError) as err:
        plan(loop, task, start)
    assert reason in str(err.value)


def test_a_task_whose_progression_grows_without_end_gets_a_planning_error() -> None:
    # test_ltl's BLOW_UP along a corridor of 80 cells without a landmark: each step of the
    # search progresses it further, until a progression is past ltl's limits
    from test_ltl import BLOW_UP
    corridor = [(i, i + 1, 1) for i in range(88)]
    graph = labelled_graph(corridor, {81 + i: name for i, name in enumerate("ABCDEFGH")})
    with pytest.raises(PlanningError, match="cannot be planned: a progression of the formula "
                                            "grows past"):
        plan(graph, BLOW_UP, 0, deadline=None)  # the limit, not a deadline, stops it


def test_the_one_landmark_that_blocks_is_named(loop):
    loop.remove_edge(1, 2)  # now only A's side is cut: B is reached through C alone
    with pytest.raises(PlanningError, match="at_b is never reachable from cell 0 without "
                                            "entering at_c$"):
        plan(loop.copy(), "at_b F at_c ! G &", 0)


def test_disconnected_goal_is_unreachable(loop):
    loop.add_node(9, props=frozenset({"at_d"}), landmark="D")
    with pytest.raises(PlanningError, match="at_d is not reachable from cell 0"):
        plan(loop, "at_d F", 0)


def test_one_way_edges_are_followed_only_forwards():
    """A directed ring 0 -> 1(A) -> 2 -> 3(B) -> 0: from B, A is three moves on, not one back."""
    ring = labelled_graph([(0, 1, 1), (1, 2, 1), (2, 3, 1), (3, 0, 1)], {1: "A", 3: "B"},
                          directed=True)
    check(ring, "at_a F", 3, [3, 0, 1], 2)
    check(ring, "at_b F at_a F &", 2, [2, 3, 0, 1], 3)
    dead_end = labelled_graph([(0, 1, 1), (1, 2, 1), (2, 3, 1)], {1: "A", 3: "B"}, directed=True)
    with pytest.raises(PlanningError, match="at_a is not reachable from cell 3"):
        plan(dead_end, "at_a F", 3)


def test_plan_ends_gives_the_cheapest_plan_to_each_end_that_meets_the_task_first(loop):
    """From 0 "reach B or C" is met at B (3) along the top and at C (5) along the bottom; 6 is
    reached only through one of them, so it is no end (that plan would go on after the task was
    met). "reach A" has one end, however far round the ring A could also be reached."""
    found = plan_ends(loop, "at_b at_c | F", 0, limit=5)
    assert [(p.cells, p.cost) for p in found] == [([0, 1, 2, 3], 3.0), ([0, 4, 5], 3.0)]
    assert (found[0].cells, found[0].cost) == (plan(loop, "at_b at_c | F", 0).cells, 3.0)
    assert [p.cells for p in plan_ends(loop, "at_b at_c | F", 0, limit=1)] == [[0, 1, 2, 3]]
    assert [p.cells for p in plan_ends(loop, "at_a F", 0, limit=5)] == [[0, 1]]
    with pytest.raises(PlanningError, match="the start, cell 1 \\(A\\), is at_a, which the task"):
        plan_ends(loop, "at_b F at_a ! G &", 1, limit=3)  # no plan: plan's reason
    with pytest.raises(PlanningError, match="infinite-trace task"):
        plan_ends(loop, "at_a F G", 0, limit=3)
    with pytest.raises(PlanningError, match="limit must be at least 1"):
        plan_ends(loop, "at_a F", 0, limit=0)


def test_bad_edge_length_is_an_error(loop):
    loop.edges[0, 1]["length"] = -1.0
    with pytest.raises(PlanningError, match="edge 0-1 has no valid 'length'"):
        plan(loop, "at_b F", 0)


def grid_map(side: int, landmarks: dict[tuple[int, int], str]) -> nx.Graph:
    """A side x side grid of 1 m edges, cells numbered row by row from (0, 0)."""
    grid = nx.grid_2d_graph(side, side)
    graph = labelled_graph([(a, b, 1) for a, b in grid.edges], landmarks)
    return nx.convert_node_labels_to_integers(graph, ordering="sorted")


def test_search_is_bounded():
    graph = grid_map(30, {(29, 29): "Far", (0, 29): "Side"})
    with pytest.raises(PlanningError, match="search budget exhausted: max_expansions=50"):
        plan(graph, "at_side at_far F & F", 0, max_expansions=50)
    assert plan(graph, "at_side at_far F & F", 0).cost == pytest.approx(29 + 29)
    with pytest.raises(PlanningError, match="search budget exhausted: max_expansions=3"):
        plan(graph, "at_side F G at_far F G &", 0, max_expansions=3)  # a lasso search too
    found = plan(graph, "at_side F G at_far F G &", 0)
    assert found.cost == pytest.approx(29) and found.cycle_cost == pytest.approx(58)


def test_nested_until_formulas_end_and_long_formulas_are_refused_quickly(loop):
    nested = "at_a at_b & F G true G at_a at_c U U at_c at_a & G U U"
    with pytest.raises(PlanningError, match="unsatisfiable|never|no path"):
        plan(loop, nested, 0)  # needs a cell that is both A and C: the search must still end
    with pytest.raises(PlanningError, match="formula too long: 3001 operators and operands"):
        plan(loop, "at_a" + " X" * 3000, 0)


def test_formula_facts():
    f = ltl.parse_postfix("at_a at_b F & F at_c ! at_d ! & G & at_e at_f | F &")
    assert required(f) == {"at_a", "at_b"}
    assert avoided(f) == {"at_c", "at_d"}
    assert required(ltl.parse_postfix("at_a ! at_b U")) == {"at_b"}


# --------------------------------------------------------------------------- randomised check

PATTERNS = ["{a} F", "{a} {b} F & F", "{a} {b} {c} F & F & F", "{a} F {b} ! G &",
            "{a} {b} F & F {c} ! G &", "{b} ! {a} U", "{a} F {b} F |", "{a} F {b} F &",
            "{a} F {b} F | {c} ! G &", "{c} ! {a} U {b} ! G &", "{a} {b} ! U {b} F &",
            "{a} X", "{a} ! X {b} F &", "{a} X X {b} F |", "{a} {b} X & F"]


def random_map(rng: random.Random, n: int) -> nx.Graph:
    """A connected random graph with random (not necessarily metric) lengths, 4 landmarks."""
    while True:
        graph = nx.gnp_random_graph(n, 0.35, seed=rng.randrange(10**9))
        if nx.is_connected(graph):
            break
    edges = [(u, v, rng.choice([1, 2, 3, 5, 8])) for u, v in graph.edges]
    return labelled_graph(edges, dict(zip(rng.sample(range(n), 4), "ABCD")))


def explicit_optimum(graph: nx.Graph, task: ltl.Formula, start: int) -> float:
    """Cheapest accepting path by Dijkstra on the whole reachable product, built up front, with
    hovering always allowed (the planner hovers only for X: this checks that it need not)."""
    product = nx.DiGraph()
    frontier, seen = [(start, task)], {(start, task)}
    goal = "accept"
    while frontier:
        cell, f = frontier.pop()
        label = graph.nodes[cell]["props"]
        if ltl.holds_at_end(f, label):
            product.add_edge((cell, f), goal, length=0.0)
        rest = ltl.progress(f, label)
        if rest == ltl.FALSE:
            continue
        moves = [(n, graph.edges[cell, n]["length"]) for n in graph[cell]]
        for nxt, length in moves + [(cell, 0.0)]:
            product.add_edge((cell, f), (nxt, rest), length=length)
            if (nxt, rest) not in seen:
                seen.add((nxt, rest))
                frontier.append((nxt, rest))
    if goal not in product:
        return math.inf
    try:
        return nx.shortest_path_length(product, (start, task), goal, weight="length")
    except nx.NetworkXNoPath:
        return math.inf


def simple_path_optimum(graph: nx.Graph, task: ltl.Formula, start: int) -> float:
    best = math.inf
    for target in graph:
        paths = [[start]] if target == start else nx.all_simple_paths(graph, start, target)
        for path in paths:
            if ltl.accepts(task, trace(graph, path)):
                best = min(best, nx.path_weight(graph, path, "length"))
    return best


def random_cases(rng: random.Random, count: int, patterns: list[str], sizes: tuple[int, int]):
    """(graph, task, start) on random maps, each task a random pattern over its landmarks."""
    for _ in range(count):
        graph = random_map(rng, rng.randint(*sizes))
        names = ["at_a", "at_b", "at_c", "at_d"]
        rng.shuffle(names)
        task = ltl.parse_postfix(rng.choice(patterns).format(a=names[0], b=names[1],
                                                              c=names[2]))
        yield graph, task, rng.randrange(len(graph))


def test_random_tasks_against_brute_force():
    rng = random.Random(20260101)
    planned = failed = 0
    for graph, task, start in random_cases(rng, 120, PATTERNS, (5, 8)):
        exact = explicit_optimum(graph, task, start)
        try:
            found = plan(graph, task, start)
        except PlanningError as err:
            assert exact == math.inf, f"{ltl.to_infix(task)} from {start}: {err}"
            failed += 1
            continue
        planned += 1
        assert found.cells[0] == start
        assert all(graph.has_edge(a, b) or a == b for a, b in itertools.pairwise(found.cells))
        assert ltl.accepts(task, trace(graph, found.cells)), ltl.to_infix(task)
        flown = sum(graph.edges[a, b]["length"] for a, b in itertools.pairwise(found.cells)
                    if a != b)
        assert found.cost == pytest.approx(flown)
        assert found.cost == pytest.approx(exact)
        if not has_next(task):  # with X the optimum may hover or revisit; simple paths suffice
            assert found.cost <= simple_path_optimum(graph, task, start) + 1e-9
        if ltl.semantics(task) == ltl.FINITE:
            ends = plan_ends(graph, task, start, limit=len(graph))
            assert (ends[0].cells, ends[0].cost) == (found.cells, found.cost)
            assert len({p.cells[-1] for p in ends}) == len(ends)
            assert [p.cost for p in ends] == sorted(p.cost for p in ends)
            for p in ends:  # each meets the task, first at its last cell
                assert ltl.accepts(task, trace(graph, p.cells))
                assert not any(ltl.accepts(task, trace(graph, p.cells[:i]))
                               for i in range(1, len(p.cells)))
    assert planned > 60 and failed > 5  # both outcomes are exercised


def test_random_tasks_on_one_way_maps_against_brute_force():
    """Random maps with every edge one way (in a random direction, some both): the plan follows
    the edges' directions and costs what the explicit product's optimum costs."""
    rng = random.Random(20260102)
    planned = 0
    for _ in range(80):
        both = random_map(rng, rng.randint(5, 8))
        one_way = nx.DiGraph()
        one_way.add_nodes_from(both.nodes(data=True))
        for u, v, data in both.edges(data=True):
            for a, b in [(u, v), (v, u)] if rng.random() < 0.3 else [rng.choice([(u, v), (v, u)])]:
                one_way.add_edge(a, b, **data)
        task = ltl.parse_postfix(rng.choice(PATTERNS[:6]).format(a="at_a", b="at_b", c="at_c"))
        start = rng.randrange(len(one_way))
        exact = explicit_optimum(one_way, task, start)
        try:
            found = plan(one_way, task, start)
        except PlanningError:
            assert exact == math.inf
            continue
        planned += 1
        assert all(one_way.has_edge(a, b) or a == b for a, b in itertools.pairwise(found.cells))
        assert found.cost == pytest.approx(exact)
    assert planned > 30


def test_a_strictly_ordered_visit_of_four_landmarks_keeps_its_order():
    """The Lang2LTL strictly ordered visit of a, b, c, d (each once, in this order; the file's
    formula) over four Helsinki landmarks: planned, in that order, no landmark of the four
    visited twice."""
    from lang2ltl_patterns import file_patterns
    from osm_map_server.environment import load_environment
    env = load_environment("helsinki")
    names = ["Porthania", "Ateneum", "Kinopalatsi", "Finnish National Theatre"]
    places = dict(zip("abcd", (env.landmark(n).proposition for n in names)))
    text = file_patterns(shared_data("lang2ltl-symbolic"))[("strictly_ordered_visit", 4)]
    task = ltl.parse_prefix(text, places)
    found = plan(env.graph, task, env.home_cell)
    assert [n for n in found.landmarks if n in names] == names
    assert ltl.accepts(task, trace(env.graph, found.cells))
    with pytest.raises(PlanningError, match="no trace that starts at"):  # b before a: never
        plan(env.graph, task, env.landmark("Ateneum").cell)
