"""Lassos for infinite-trace tasks (patrols, responses): known answers on hand-made graphs, the
reason when there is none, a randomised check against brute force over the map's lassos with an
independent fixpoint semantics, and the planning deadline."""
from __future__ import annotations

import itertools
import math
import random
import re

import networkx as nx
import pytest

from ltl_lasso_reference import holds_on_lasso
from ltl_planner_node import budget, lasso, ltl, planner
from ltl_planner_node.planner import PlanningError, plan, trace
from test_planner import grid_map, labelled_graph, random_cases


@pytest.fixture
def corridor() -> nx.Graph:
    """1(A) -2- 0 -3- 2(B), and B -1- 3 -1- 4(C) -1- 1: a ring A 0 B 3 C."""
    return labelled_graph([(1, 0, 2), (0, 2, 3), (2, 3, 1), (3, 4, 1), (4, 1, 1)],
                          {1: "A", 2: "B", 4: "C"})


def lasso_holds(graph: nx.Graph, task: ltl.Formula, found: planner.Plan) -> bool:
    """The plan, flown forever (a plan without a cycle stays at its last cell)."""
    prefix = trace(graph, found.cells[:-1] if found.cycle else found.cells)
    cycle = trace(graph, found.cycle or found.cells[-1:])
    if not found.cycle:
        prefix = prefix[:-1]
    return holds_on_lasso(task, prefix, cycle)


def test_patrol_of_two_places_is_a_cycle(corridor):
    task = ltl.parse_postfix("at_a F G at_b F G &")
    found = plan(corridor, task, 0)
    assert found.semantics == ltl.INFINITE
    assert found.cells == [0, 1] and found.cost == pytest.approx(2)  # the nearer place first
    assert found.cycle == [1, 4, 3, 2, 3, 4]  # A C 3 B 3 C (A): 6 m; through 0 it is 8 or 10
    assert found.cycle_cost == pytest.approx(6)
    assert set(found.cycle_landmarks) == {"A", "B", "C"}
    assert lasso_holds(corridor, task, found)


def test_patrol_avoiding_a_place_takes_the_other_way(corridor):
    task = ltl.parse_postfix("at_a F G at_b F G & at_c ! G &")
    found = plan(corridor, task, 0)
    assert found.cells == [0] and found.cycle == [0, 1, 0, 2]  # the lap begins at the start
    assert found.cycle_cost == pytest.approx(10)
    assert lasso_holds(corridor, task, found)


def test_a_task_met_by_staying_is_a_finite_plan(corridor):
    found = plan(corridor, "at_a F G", 0)  # G F a: reach a and stay
    assert (found.cells, found.cycle, found.cycle_cost) == ([0, 1], [], 0.0)
    found = plan(corridor, "at_a at_b F -> G", 0)  # never at a: nothing to answer
    assert (found.cells, found.cycle, found.cost) == ([0], [], 0.0)
    found = plan(corridor, "at_a at_b F -> G", 1)  # starts at a: b must follow
    assert found.cells[-1] == 2 and found.cycle == [] and found.cost == pytest.approx(3)


def test_cycle_weight_trades_the_way_in_for_the_lap():
    """From s, patrol a and b: near the start a long lap, far away a short one."""
    graph = labelled_graph([(0, 1, 1), (1, 2, 10),                   # s A -10- B: lap 22 from s
                            (0, 3, 20), (3, 4, 1), (4, 5, 1)],       # far: A' B' lap 2
                           {1: "A", 2: "B", 4: "A", 5: "B"})
    graph.nodes[4]["props"], graph.nodes[5]["props"] = frozenset({"at_a"}), frozenset({"at_b"})
    task = "at_a F G at_b F G &"
    near = plan(graph, task, 0, cycle_weight=0.1)  # the near lap: A B (A), from A
    assert near.cells == [0, 1] and near.cycle == [1, 2] and near.cycle_cost == pytest.approx(20)
    far = plan(graph, task, 0, cycle_weight=10.0)
    assert far.cells == [0, 3, 4] and far.cycle == [4, 5] and far.cost == pytest.approx(21)


@pytest.mark.parametrize("task, start, reason", [
    ("at_a F G at_a ! G &", 0, "unsatisfiable: no infinite sequence of this map's cells"),
    ("at_a F G at_b ! G &", 2, "the start, cell 2 (B), is at_b, which the task avoids"),
    ("at_a F G at_b F G & at_c ! G & at_d ! G &", 1,
     "at_b is never reachable from cell 1 (A) without entering at_c or at_d"),
])
def test_no_lasso_says_why(corridor, task, start, reason):
    corridor.nodes[0].update(props=frozenset({"at_d"}), landmark="D")  # A's ways to B: D or C
    with pytest.raises(PlanningError) as err:
        plan(corridor, task, start)
    assert reason in str(err.value)


def brute_force(graph: nx.Graph, task: ltl.Formula, start: int, weight: float,
                longest: int = 4) -> float:
    """The cheapest prefix + weight x cycle over the map's lassos with short prefixes and
    cycles (staying in a cell included), by the fixpoint reference semantics."""
    def walks(first: int, length: int):
        paths = [[first]]
        for _ in range(length):
            paths = [p + [n] for p in paths for n in graph[p[-1]]]
            yield from paths
    def cost(cells):
        return sum(graph.edges[a, b]["length"] for a, b in itertools.pairwise(cells))
    best = math.inf
    for prefix in [[start], *walks(start, longest)]:
        here = prefix[-1]
        cycles = [([here], 0.0)] + [(c[:-1], cost(c)) for c in walks(here, longest)
                                   if c[-1] == here]
        for cycle, lap in cycles:
            total = cost(prefix) + weight * lap
            if total < best and holds_on_lasso(task, trace(graph, prefix[:-1]),
                                               trace(graph, cycle)):
                best = total
    return best


RECURRENT = ["{a} F G", "{a} F G {b} F G &", "{a} F G {b} F G & {c} ! G &", "{a} {b} F -> G",
             "{a} {b} F & F G", "{a} F G {b} {c} F -> G &", "{a} F G {b} ! {c} U &"]


def test_random_lassos_against_brute_force():
    rng = random.Random(14)
    planned = failed = 0
    for graph, task, start in random_cases(rng, 60, RECURRENT, (4, 6)):
        exact = brute_force(graph, task, start, 2.0)
        try:
            found = plan(graph, task, start, cycle_weight=2.0)
        except PlanningError as err:
            assert exact == math.inf, f"{ltl.to_infix(task)} from {start}: {err}"
            failed += 1
            continue
        planned += 1
        assert lasso_holds(graph, task, found), ltl.to_infix(task)
        cells = found.cells + found.cycle + found.cycle[:1]
        assert all(graph.has_edge(a, b) or a == b for a, b in itertools.pairwise(cells))
        assert found.cost + 2.0 * found.cycle_cost <= exact + 1e-9, ltl.to_infix(task)
    assert planned > 30 and failed > 3


# --------------------------------------------------------------------------- the deadline

def test_the_deadline_ends_a_search_with_a_clear_error(monkeypatch):
    """A search far larger than its deadline: the clock is the planner's own, advanced 1 ms at
    every look, so the test does not depend on this machine's speed."""
    clock = itertools.count()
    monkeypatch.setattr(budget.time, "monotonic", lambda: next(clock) / 1000)
    graph = grid_map(40, {(39, 39): "Far", (0, 39): "Side", (39, 0): "Other"})
    task = "at_side F at_far F & at_other F &"  # 3,275 expansions to the optimum
    with pytest.raises(PlanningError, match=r"search budget exhausted after 0\.\d\d s "
                                            r"\(deadline=0.2 s; \d+ product states expanded\)"):
        plan(graph, task, 0, deadline=0.2)  # 200 looks at the clock
    monkeypatch.undo()
    assert plan(graph, task, 0).cost == pytest.approx(117)


STRICT_PATROL = ltl.parse_prefix(  # strictly ordered patrolling of a, b, c: a large automaton
    "& & & G F & a F & b F c & U ! b a U ! c b & G i b W b & ! b W ! b a G i c W c & ! c W ! c b "
    "& G i a W a & ! a W ! a b G i b W b & ! b W ! b c",
    {p: ltl.proposition(p.upper()) for p in "abc"})


def test_a_step_cut_by_the_deadline_leaves_nothing_cached():
    """The deadline's check raises inside an automaton step: the step is abandoned, and the
    same step asked again later is whole (no half-built branches were kept)."""
    obligations = frozenset((ltl.nnf(STRICT_PATROL),))
    looks = itertools.count()
    def late() -> None:
        if next(looks) == 3:
            raise budget.SearchCut("past the deadline")
    with pytest.raises(budget.SearchCut):
        ltl.lasso_steps(obligations, frozenset({"at_a"}), late)
    after_the_cut = ltl.lasso_steps(obligations, frozenset({"at_a"}))
    ltl._STEPS.clear()
    ltl._WAYS.clear()
    assert after_the_cut == ltl.lasso_steps(obligations, frozenset({"at_a"})) and after_the_cut


def test_a_lasso_search_past_its_deadline_answers_with_what_it_found(monkeypatch):
    """A patrol whose search the deadline cuts (the planner's clock advanced 1 ms at every
    look, inside automaton steps too): a clear budget error, or the best lasso found so far,
    marked not optimal; never a search that runs on."""
    graph = grid_map(12, {(11, 11): "A", (0, 11): "B", (11, 0): "C"})
    lasso._AUTOMATA.clear()  # build the automaton under the deadline, as for a new task
    ltl._STEPS.clear()
    ltl._WAYS.clear()
    clock = itertools.count()
    monkeypatch.setattr(budget.time, "monotonic", lambda: next(clock) / 1000)
    try:
        found = plan(graph, STRICT_PATROL, 0, deadline=0.05)
    except PlanningError as err:
        assert re.search(r"search budget exhausted after 0\.0\d s \(deadline=0.05 s", str(err))
    else:
        assert not found.optimal and found.cycle
    monkeypatch.undo()
    found = plan(graph, STRICT_PATROL, 0)
    assert found.optimal and lasso_holds(graph, STRICT_PATROL, found)


def test_bad_deadline_and_weight_are_errors(corridor):
    with pytest.raises(PlanningError, match="deadline must be a positive number"):
        plan(corridor, "at_a F", 0, deadline=0)
    with pytest.raises(PlanningError, match="cycle_weight must be >= 0"):
        plan(corridor, "at_a F G", 0, cycle_weight=-1)
