"""Cheapest plans on a map graph for an LTL task: a path for a finite task (LTLf), a lasso (prefix,
then a cycle forever) for an infinite-trace task (``ltl.semantics``; the lasso search is in
`lasso`). Every search is bounded by expansions and by a deadline in seconds.

A finite task is planned by search over (cell, progressed formula).

The map graph is a labelled transition system: a state is a cell, a move goes to a neighbouring
cell at the cost of the edge ``length`` (metres), and a cell's label is its ``props``. An
``nx.DiGraph`` is planned on as directed (a move only along an edge's direction: the poses of a
walker who can step forward but not back); an ``nx.Graph``'s edges go both ways. The
product state (c, φ) means "φ must hold on the trace from c on". It is accepting when
``ltl.holds_at_end(φ, label(c))`` (the trace may end at c), and its successors are
(c', progress(φ, label(c))) for the neighbours c' of c. Progression is computed lazily, only for
the product states the search reaches (never an automaton up front), and successors whose
formula progressed to FALSE are pruned.

Hovering, a repeated state in the trace, is a successor only when the formula contains X. LTLf
without X is stutter-invariant: repeating a state can neither make an X-free task satisfiable
nor its plan cheaper, so hovering would only grow the search. With X it matters: ``at_a at_a X
&`` ("be at a, and at a next") is met only by staying. A hover costs 0 m (nothing is flown) and
appears in the plan as a repeated cell.

The search is A* with an admissible bound built from the formula and graph distances to landmark
cells: ``F (a & F b)`` from c costs at least d(c, a) + d(a, b), ``&`` takes the larger bound, ``|``
the smaller, and a proposition false in c makes the state a dead end. Distances come from
Dijkstra runs from the landmark cells, computed once per graph and kept in the graph's
`MapIndex` (with its adjacency and labels) while the graph object lives: a map graph is read-only
once planned on. Queue ties break on cost so far, then cell id, then insertion order, so one
graph and task always give the same plan. `plan_ends` carries the same search on past its first
answer, for the cheapest plan to each of several end cells.
"""
from __future__ import annotations

import contextlib
import gc
import heapq
import itertools
import math
import weakref
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, dijkstra

from . import lasso, ltl
from .budget import Budget, SearchCut
from .ltl import FALSE, Formula

NO_PROPS: frozenset[str] = frozenset()
DEFAULT_MAX_EXPANSIONS = 200_000
DEFAULT_DEADLINE_S = 2.0
# A lap counts ten times its length against the prefix, as in P-MAS-TG's examples (beta = 10):
# a patrol is flown many times, its way in once.
DEFAULT_CYCLE_WEIGHT = 10.0
# Limits that keep the formula functions (recursive, like the formulas) far from Python's
# recursion limit and every state cheap to hash: the task as written (any progression of it is
# held to ltl.MAX_PROGRESSION_SIZE and ltl.MAX_PROGRESSION_DEPTH by ltl.progress).
MAX_FORMULA_SIZE = 400
MAX_FORMULA_DEPTH = 100


@dataclass
class Plan:
    """The cheapest satisfying plan. A finite task's is a path: `cells` (start first), its
    landmarks, `cost` in metres. An infinite-trace task's is a lasso: `cells` lead to the
    cycle's first cell, `cycle` is one lap from there (its last cell leads back to cycle[0];
    [] when the task is met by staying at cells[-1]), `cycle_cost` the metres of one lap.
    `optimal` is False when the deadline cut a lasso search after a lasso was found."""
    cells: list[int]
    landmarks: list[str]
    propositions: list[str]
    cost: float
    formula: Formula
    expansions: int = 0
    semantics: str = ltl.FINITE
    cycle: list[int] = field(default_factory=list)
    cycle_landmarks: list[str] = field(default_factory=list)
    cycle_cost: float = 0.0
    optimal: bool = True


class PlanningError(ValueError):
    """No plan for the task; the message says why."""


def plan(graph: nx.Graph, formula: Formula | str, start: int, *,
         max_expansions: int = DEFAULT_MAX_EXPANSIONS,
         deadline: float | None = DEFAULT_DEADLINE_S,
         cycle_weight: float = DEFAULT_CYCLE_WEIGHT) -> Plan:
    """The cheapest plan from `start` whose trace of cell labels satisfies `formula`: a path
    for a finite task (LTLf), a lasso minimising cost + cycle_weight x cycle_cost for an
    infinite-trace one (``ltl.semantics``).

    `formula` is a Formula or its postfix text; `deadline` is the seconds the search may take
    (None: no limit). Raises PlanningError with the reason: malformed or oversized formula,
    start not a cell, propositions the map does not have, an unsatisfiable task (naming the
    landmark that blocks it where one can be named), or the search budget spent.
    """
    if not 0 <= cycle_weight < math.inf:
        raise PlanningError(f"cycle_weight must be >= 0, got {cycle_weight}")
    index, task = _checked_task(graph, formula, start, max_expansions, deadline)
    budget = Budget(max_expansions, deadline)
    with _collector_paused():
        if ltl.semantics(task) == ltl.INFINITE:
            return _plan_lasso(index, task, start, cycle_weight, budget)
        return _plan_path(index, task, start, budget)


def plan_ends(graph: nx.Graph, formula: Formula | str, start: int, limit: int, *,
              max_expansions: int = DEFAULT_MAX_EXPANSIONS,
              deadline: float | None = DEFAULT_DEADLINE_S) -> list[Plan]:
    """The cheapest plan to each of up to `limit` different end cells of a finite task, cheapest
    first (the first is `plan`'s). A plan stops the first time its task is met (the search never
    extends an accepting state), so each is a different way to do the task, not one way and a
    walk after it: "go to the end of the hall" ends at each hall end the walker can reach.

    The same search as `plan`, carried on past its first answer; fewer than `limit` plans when
    the budget runs out or no other end exists. Raises PlanningError as `plan` does, and for an
    infinite-trace task (a lasso has no end cell).
    """
    if limit < 1:
        raise PlanningError(f"limit must be at least 1, got {limit}")
    index, task = _checked_task(graph, formula, start, max_expansions, deadline)
    if ltl.semantics(task) == ltl.INFINITE:
        raise PlanningError(f"the formula {ltl.to_infix(task)} is an infinite-trace task: its "
                            "plan is a lasso, with no end cell")
    budget = Budget(max_expansions, deadline)
    with _collector_paused():
        product = _Product(index, task, budget.check)
        found: dict[int, tuple[list[int], float]] = {}
        for cells, cost in product.accepting(start, budget):
            found.setdefault(cells[-1], (cells, cost))
            if len(found) == limit:
                break
        if not found:
            raise _no_path(index, task, start, budget, product)
    return [_path_plan(index, task, cells, cost, budget.expansions)
            for cells, cost in sorted(found.values(), key=lambda found: found[1])]


def _checked_task(graph: nx.Graph, formula: Formula | str, start: int, max_expansions: int,
                  deadline: float | None) -> tuple["MapIndex", Formula]:
    """The graph's index and the task, or PlanningError naming what is wrong with the request."""
    task = as_formula(formula)
    check_size(task)
    if start not in graph:
        raise PlanningError(f"start cell {start!r} is not a cell of the map graph")
    if max_expansions < 1:
        raise PlanningError(f"max_expansions must be at least 1, got {max_expansions}")
    if deadline is not None and not deadline > 0:
        raise PlanningError(f"deadline must be a positive number of seconds, got {deadline}")
    index = MapIndex.of(graph)
    unknown = ltl.propositions(task) - index.propositions
    if unknown:
        known = ", ".join(sorted(index.propositions)) or "none"
        raise PlanningError(f"unknown proposition(s) {', '.join(sorted(unknown))}: not in the "
                            f"map (the map has {known})")
    return index, task


@contextlib.contextmanager
def _collector_paused():
    """Python's cyclic garbage collector off while a search runs: a search allocates hundreds
    of thousands of small objects (hardly any in reference cycles), which set off full
    collections over every object of the process, up to ~0.1 s each; they run between plans
    instead."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _plan_path(index: "MapIndex", task: Formula, start: int, budget: Budget) -> Plan:
    """The cheapest path for a finite task (LTLf)."""
    product = _Product(index, task, budget.check)
    found = product.search(start, budget)
    if found is None:
        raise _no_path(index, task, start, budget, product)
    cells, cost = found
    return _path_plan(index, task, cells, cost, budget.expansions)


def _no_path(index: "MapIndex", task: Formula, start: int, budget: Budget,
             product: "_Product") -> PlanningError:
    """The error for a finite task whose search found no accepting path."""
    return PlanningError(_why_no_plan(
        index, task, start, budget, product.exhausted,
        lambda first: _satisfiable(product, first, set(index.labels.values()), budget)))


def _path_plan(index: "MapIndex", task: Formula, cells: list[int], cost: float,
               expansions: int) -> Plan:
    names = _landmarks(index, cells)
    return Plan(cells=cells, landmarks=names, propositions=[ltl.proposition(n) for n in names],
                cost=cost, formula=task, expansions=expansions)


def _plan_lasso(index: "MapIndex", task: Formula, start: int, weight: float,
                budget: Budget) -> Plan:
    """The cheapest lasso for an infinite-trace task (see `lasso`)."""
    reading = ltl.nnf(task)
    relevant = ltl.propositions(reading)
    keys = lasso.map_keys(index, relevant, start, stutter=not has_next(reading))
    found = lasso.cheapest_lasso(keys, reading, weight, budget)
    if found is None:
        labels = {label & relevant for label in index.labels.values()}
        def satisfiable(first: frozenset[str] | None) -> bool:
            if budget.exhausted:
                return True  # undecided: the answer is that the budget ran out
            check = budget.remaining()
            shown = lasso.label_keys(labels, None if first is None else first & relevant)
            return lasso.cheapest_lasso(shown, reading, 0.0, check) is not None \
                or check.exhausted is not None
        raise PlanningError(_why_no_plan(index, task, start, budget,
                                         budget.exhausted is None, satisfiable))
    names = _landmarks(index, found.prefix)
    return Plan(cells=found.prefix, landmarks=names,
                propositions=[ltl.proposition(n) for n in names], cost=found.prefix_cost,
                formula=task, expansions=found.expansions, semantics=ltl.INFINITE,
                cycle=found.cycle, cycle_landmarks=_landmarks(index, found.cycle),
                cycle_cost=found.cycle_cost, optimal=found.optimal)


def check_size(task: Formula) -> None:
    """PlanningError when a task is too long or nested too deeply to plan."""
    size, depth = ltl.formula_size(task), ltl.formula_depth(task)
    if size > MAX_FORMULA_SIZE:
        raise PlanningError(f"formula too long: {size} operators and operands "
                            f"(at most {MAX_FORMULA_SIZE})")
    if depth > MAX_FORMULA_DEPTH:
        raise PlanningError(f"formula nested too deeply: {depth} levels (at most "
                            f"{MAX_FORMULA_DEPTH})")


def prepare(graph: nx.Graph) -> None:
    """Build the graph's index and every landmark cell's distance table now (the node does this
    when a map arrives), so that the first plan on it is as fast as the ones after."""
    index = MapIndex.of(graph)
    for cells in index.cells_with.values():
        for cell in cells:
            index.distances((cell,))


def as_formula(formula: Formula | str) -> Formula:
    """A Formula from a Formula or postfix text; malformed text raises PlanningError."""
    if isinstance(formula, str):
        try:
            return ltl.parse_postfix(formula)
        except ltl.LTLSyntaxError as err:
            raise PlanningError(f"malformed formula: {err}") from err
    return formula


def trace(graph: nx.Graph, cells: Iterable[int]) -> list[frozenset[str]]:
    """The trace of a path: each cell's label, in order."""
    return [frozenset(graph.nodes[c].get("props", NO_PROPS)) for c in cells]


def has_next(f: Formula) -> bool:
    """Whether the formula uses X anywhere."""
    return isinstance(f, tuple) and (f[0] == "X" or any(has_next(a) for a in f[1:]))


# --------------------------------------------------------------------------- the map graph

_INDEXES: "weakref.WeakKeyDictionary[nx.Graph, MapIndex]" = weakref.WeakKeyDictionary()


class MapIndex:
    """What planning reads from a map graph, in plain containers, plus graph distances from
    landmark cells computed on demand. Built once per graph object (rebuilt if its number of
    nodes changes): change a planned-on graph's edges, labels or lengths only by building a new
    graph."""

    def __init__(self, graph: nx.Graph):
        self.size = graph.number_of_nodes()
        self.directed = graph.is_directed()
        self.cells = sorted(graph)
        self.position = {c: i for i, c in enumerate(self.cells)}
        self.labels = {c: frozenset(graph.nodes[c].get("props") or NO_PROPS) for c in self.cells}
        self.landmark = {c: graph.nodes[c].get("landmark") for c in self.cells}
        self.edges = [(u, v, _length(u, v, length))
                      for u, v, length in graph.edges(data="length")]
        moves: dict[int, list[tuple[int, float]]] = {c: [] for c in self.cells}
        for u, v, length in self.edges:
            moves[u].append((v, length))
            if v != u and not self.directed:
                moves[v].append((u, length))
        self.moves = {c: tuple(sorted(m)) for c, m in moves.items()}
        cells_with: dict[str, list[int]] = {}
        for c in self.cells:
            for p in self.labels[c]:
                cells_with.setdefault(p, []).append(c)
        self.cells_with = {p: tuple(cs) for p, cs in cells_with.items()}
        self.propositions = frozenset(self.cells_with)
        self._matrix: csr_matrix | None = None
        self._arcs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._distances: dict[tuple[int, ...], np.ndarray] = {}
        self.key_graphs: dict = {}  # lasso.map_keys' cache

    @classmethod
    def of(cls, graph: nx.Graph) -> "MapIndex":
        index = _INDEXES.get(graph)
        if index is None or index.size != graph.number_of_nodes():
            index = _INDEXES[graph] = cls(graph)
        return index

    def distances(self, sources: tuple[int, ...]) -> np.ndarray:
        """Graph distance from every cell to the nearest of `sources`, by position (on a
        directed graph: along the edges' direction, so Dijkstra runs on the reversed edges)."""
        found = self._distances.get(sources)
        if found is None:
            if self._matrix is None:
                self._matrix = self._adjacency_matrix()
            rows = dijkstra(self._matrix, directed=self.directed,
                            indices=[self.position[c] for c in sources], min_only=True)
            found = self._distances[sources] = np.asarray(rows).ravel()
            found.flags.writeable = False
        return found

    def arcs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every move of the map as (from, to, metres) arrays, cells by position: each edge
        both ways on an undirected graph, along its direction on a directed one."""
        if self._arcs is None:
            position = self.position
            tail = np.array([position[u] for u, _, _ in self.edges], dtype=np.int64)
            head = np.array([position[v] for _, v, _ in self.edges], dtype=np.int64)
            lengths = np.array([length for _, _, length in self.edges], dtype=float)
            if not self.directed:
                tail, head = np.concatenate([tail, head]), np.concatenate([head, tail])
                lengths = np.concatenate([lengths, lengths])
            self._arcs = (tail, head, lengths)
        return self._arcs

    def reachable(self, start: int, blocked: frozenset[str]) -> np.ndarray:
        """Whether each cell (by position) can be reached from `start` without entering a cell
        labelled with any of `blocked` (the start itself may be one)."""
        tail, head, _ = self.arcs()
        allowed = np.ones(len(self.cells), dtype=bool)
        allowed[[self.position[c] for p in blocked for c in self.cells_with.get(p, ())]] = False
        allowed[self.position[start]] = True
        kept = allowed[tail] & allowed[head]
        moves = csr_matrix((np.ones(int(kept.sum())), (tail[kept], head[kept])),
                           shape=(len(self.cells),) * 2)
        seen = np.zeros(len(self.cells), dtype=bool)
        seen[breadth_first_order(moves, self.position[start], directed=True,
                                 return_predecessors=False)] = True
        return seen

    def _adjacency_matrix(self) -> csr_matrix:
        """Each edge once, undirected; a directed graph's edges reversed (v -> u), so that
        Dijkstra from the targets gives the distance to them."""
        position = self.position
        rows = [position[v if self.directed else u] for u, v, _ in self.edges]
        cols = [position[u if self.directed else v] for u, v, _ in self.edges]
        lengths = [length for _, _, length in self.edges]
        size = len(self.cells)
        return csr_matrix((lengths, (rows, cols)), shape=(size, size))


def _length(u: int, v: int, length: object) -> float:
    if not isinstance(length, (int, float)) or not 0.0 <= length < math.inf:
        raise PlanningError(f"edge {u}-{v} has no valid 'length' (metres), got {length!r}")
    return float(length)


# --------------------------------------------------------------------------- the product search

Bound = np.ndarray  # metres, by cell position


class _Product:
    """The lazy product of a map and a formula's progressions, searched by A*.

    Formulas met during the search are interned as small ints (FALSE is 0), so product states
    are int pairs that hash in constant time; nested formula tuples do not cache their hash."""

    def __init__(self, index: MapIndex, task: Formula, check: ltl.Check):
        self.index = index
        self.check = check
        self.hover = has_next(task)
        self.exhausted = False
        self.formulas: list[Formula] = []
        self._bounds: dict[int, Bound] = {}
        self._ids: dict[Formula, int] = {}
        self._next: dict[tuple[int, frozenset[str]], int] = {}
        self._end: dict[tuple[int, frozenset[str]], bool] = {}
        self._lower_bound = _LowerBound(index, check)
        self.intern(FALSE)
        self.task = self.intern(task)

    def intern(self, f: Formula) -> int:
        fid = self._ids.get(f)
        if fid is None:
            fid = self._ids[f] = len(self.formulas)
            self.formulas.append(f)
        return fid

    def bound(self, fid: int) -> Bound:
        """The A* lower bound of a formula, by cell position (computed when first needed)."""
        found = self._bounds.get(fid)
        if found is None:
            found = self._bounds[fid] = self._lower_bound.compile(self.formulas[fid])
        return found

    def progress(self, fid: int, label: frozenset[str]) -> int:
        key = (fid, label)
        nxt = self._next.get(key)
        if nxt is None:
            try:
                progressed = ltl.progress(self.formulas[fid], label, self.check)
            except ltl.ProgressionTooLarge as err:
                raise PlanningError(f"the formula {ltl.to_infix(self.formulas[self.task])} "
                                    f"cannot be planned: {err}") from err
            nxt = self._next[key] = self.intern(progressed)
        return nxt

    def ends(self, fid: int, label: frozenset[str]) -> bool:
        key = (fid, label)
        done = self._end.get(key)
        if done is None:
            done = self._end[key] = ltl.holds_at_end(self.formulas[fid], label)
        return done

    def search(self, start: int, budget: Budget) -> tuple[list[int], float] | None:
        """The cheapest accepting path as (cells, cost), or None: then `exhausted` says whether
        every reachable product state was ruled out (else the budget ran out)."""
        return next(self.accepting(start, budget), None)

    def accepting(self, start: int, budget: Budget) -> Iterator[tuple[list[int], float]]:
        """Accepting paths as (cells, cost), cheapest first, each ending at the first accepting
        state on it (an accepting state is never extended); when they run out, `exhausted` says
        whether every reachable product state was ruled out (else the budget ran out)."""
        try:
            yield from self._accepting(start, budget)
        except SearchCut:
            return  # the deadline passed inside a progression step or a bound

    def _accepting(self, start: int, budget: Budget) -> Iterator[tuple[list[int], float]]:
        labels, moves, position = self.index.labels, self.index.moves, self.index.position
        first = (start, self.task)
        best: dict[tuple[int, int], float] = {first: 0.0}
        parent: dict[tuple[int, int], tuple[int, int] | None] = {first: None}
        order = itertools.count()
        queue = [(self.bound(self.task).item(position[start]), 0.0, start, next(order),
                  self.task)]
        while queue:
            estimate, g, cell, _, fid = heapq.heappop(queue)
            if estimate == math.inf:
                break
            if g > best[(cell, fid)]:
                continue  # a cheaper copy of this state was queued later
            label = labels[cell]
            if self.ends(fid, label):
                yield _unwind(parent, (cell, fid)), g
                continue
            if not budget.spend():
                return
            rest = self.progress(fid, label)
            if rest == 0:
                continue  # progressed to FALSE
            bound = self.bound(rest)
            options = ((cell, 0.0),) + moves[cell] if self.hover else moves[cell]
            for nxt, length in options:
                cost = g + length
                state = (nxt, rest)
                if cost < best.get(state, math.inf):
                    h = bound.item(position[nxt])
                    if h == math.inf:
                        continue
                    best[state] = cost
                    parent[state] = (cell, fid)
                    heapq.heappush(queue, (cost + h, cost, nxt, next(order), rest))
        self.exhausted = True


def _unwind(parent: dict, state: tuple[int, int] | None) -> list[int]:
    cells = []
    while state is not None:
        cells.append(state[0])
        state = parent[state]
    return cells[::-1]


class _LowerBound:
    """An admissible A* heuristic: metres any path from a cell must fly to satisfy a formula,
    computed per formula for every cell at once (numpy arrays by cell position).

    A proposition false in the cell is infinite (a dead end); ``&`` is the larger bound of its
    operands, ``|`` the smaller, ``G f`` the bound of f (f holds here too); ``F f``, ``X f`` and
    ``g U f`` need f to hold at some cell t later, so cost at least d(c, t) + bound(f, t),
    minimised over the cells where f can hold at all (its anchors). For nested sequences that is
    the exact length of the unconstrained tour. Where f can hold anywhere, the bound is the
    distance to the farthest proposition that f requires."""

    def __init__(self, index: MapIndex, check: ltl.Check):
        self.index = index
        self.check = check
        self._compiled: dict[Formula, Bound] = {}
        self._anchors: dict[Formula, tuple[int, ...] | None] = {}
        self._zero = np.zeros(len(index.cells))
        self._zero.flags.writeable = False

    def compile(self, f: Formula) -> Bound:
        bound = self._compiled.get(f)
        if bound is None:
            bound = self._compiled[f] = self._compile(f)
        return bound

    def _compile(self, f: Formula) -> Bound:
        if isinstance(f, str):
            return np.where(self._holds(f), 0.0, math.inf)
        op = f[0]
        if f == FALSE:
            return self._zero + math.inf
        if op == "!" and isinstance(f[1], str):
            return np.where(self._holds(f[1]), math.inf, 0.0)
        if op in ("&", "|"):
            pick = np.maximum if op == "&" else np.minimum
            return pick.reduce([self.compile(a) for a in f[1:]])
        if op == "G":
            return self.compile(f[1])
        if op in ("F", "X", "U"):
            return self._eventually(f[-1])
        return self._zero  # true, negations of compound formulas

    def _holds(self, prop: str) -> np.ndarray:
        """Whether each cell is labelled with prop."""
        where = self._zero.astype(bool)
        where[[self.index.position[c] for c in self.index.cells_with.get(prop, ())]] = True
        return where

    def _eventually(self, f: Formula) -> Bound:
        """Bound for 'f holds at some later cell': the cheapest way to an anchor of f and on."""
        anchors = self.anchors(f)
        if anchors is None:
            tables = [self.index.distances(self.index.cells_with[p]) for p in sorted(required(f))]
            return np.maximum.reduce(tables) if tables else self._zero
        inner = self.compile(f)
        bound = self._zero + math.inf
        for t in anchors:
            rest = inner.item(self.index.position[t])
            if rest < math.inf:
                self.check()  # a distance table per anchor: many on a large map
                np.minimum(bound, self.index.distances((t,)) + rest, out=bound)
        return bound

    def anchors(self, f: Formula) -> tuple[int, ...] | None:
        """The cells where f can hold at the first state (None: possibly anywhere)."""
        if f not in self._anchors:
            self._anchors[f] = self._anchor_cells(f)
        return self._anchors[f]

    def _anchor_cells(self, f: Formula) -> tuple[int, ...] | None:
        if isinstance(f, str):
            return self.index.cells_with.get(f, ())
        op = f[0]
        if f == FALSE:
            return ()
        if op == "G":
            return self.anchors(f[1])
        if op not in ("&", "|", "U"):
            return None
        parts = [self.anchors(a) for a in f[1:]]
        if op == "&":
            known = [set(p) for p in parts if p is not None]
            return tuple(sorted(set.intersection(*known))) if known else None
        if any(p is None for p in parts):
            return None
        return tuple(sorted(set().union(*parts)))


# --------------------------------------------------------------------------- formula facts

def required(f: Formula) -> frozenset[str]:
    """Propositions that every trace satisfying f visits (a sound under-approximation)."""
    if isinstance(f, str):
        return frozenset((f,))
    op = f[0]
    if op == "&":
        return frozenset().union(*(required(a) for a in f[1:]))
    if op == "|":
        return frozenset.intersection(*(required(a) for a in f[1:]))
    if op in ("F", "G", "X"):
        return required(f[1])
    if op == "U":
        return required(f[2])
    return NO_PROPS  # true, false, negation


def avoided(f: Formula) -> frozenset[str]:
    """Propositions the formula forbids throughout: p for every top-level conjunct G(... & !p)."""
    def conjuncts(g: Formula) -> list[Formula]:
        if isinstance(g, tuple) and g[0] == "&":
            return [c for a in g[1:] for c in conjuncts(a)]
        return [g]
    return frozenset(n[1] for g in conjuncts(f) if isinstance(g, tuple) and g[0] == "G"
                     for n in conjuncts(g[1])
                     if isinstance(n, tuple) and n[0] == "!" and isinstance(n[1], str))


# --------------------------------------------------------------------------- why no plan

def _why_no_plan(index: MapIndex, task: Formula, start: int, budget: Budget,
                 searched_all: bool, satisfiable: Callable[[frozenset[str] | None], bool]) -> str:
    """The most specific reason that no plan satisfies the task; `satisfiable(first)` says
    whether some sequence of the map's labels (beginning with `first`, if given) satisfies it,
    ignoring adjacency (True when undecided)."""
    where = _describe_cell(index, start)
    infix = ltl.to_infix(task)
    infinite = ltl.semantics(task) == ltl.INFINITE
    kind = "infinite sequence" if infinite else "sequence"
    if not satisfiable(None):
        return f"the formula {infix} is unsatisfiable: no {kind} of this map's cells satisfies it"
    start_label = index.labels[start]
    if not satisfiable(start_label):
        blocked = sorted(start_label & avoided(task))
        if blocked:
            return f"the start, {where}, is {' and '.join(blocked)}, which the task avoids"
        return f"no {'infinite ' if infinite else ''}trace that starts at {where} satisfies {infix}"
    unreachable = _unreachable(index, task, start, where)
    if unreachable:
        return unreachable
    if not searched_all:
        return f"{budget.message()}: no plan yet for {infix} from {where}"
    return (f"no {'lasso' if infinite else 'path'} in the map from {where} satisfies {infix} "
            f"({budget.expansions} product states searched)")


def _satisfiable(product: _Product, first: frozenset[str] | None,
                 labels: set[frozenset[str]], budget: Budget) -> bool:
    """Whether some sequence of the map's labels (starting with `first` if given) satisfies the
    task, ignoring adjacency; True when still undecided within the budget's expansion count
    (in formulas) and deadline."""
    try:
        return _label_sequence_satisfies(product, first, labels, budget)
    except SearchCut:
        return True


def _label_sequence_satisfies(product: _Product, first: frozenset[str] | None,
                              labels: set[frozenset[str]], budget: Budget) -> bool:
    firsts = [first] if first is not None else sorted(labels, key=sorted)
    frontier: list[int] = []
    for label in firsts:
        if product.ends(product.task, label):
            return True
        frontier.append(product.progress(product.task, label))
    seen = set(frontier)
    while frontier:
        fid = frontier.pop()
        if fid == 0:
            continue  # FALSE
        for label in labels:
            budget.check()
            if product.ends(fid, label):
                return True
            nxt = product.progress(fid, label)
            if nxt not in seen:
                if len(seen) >= budget.allowed:
                    return True
                seen.add(nxt)
                frontier.append(nxt)
    return False


def _unreachable(index: MapIndex, task: Formula, start: int, where: str) -> str | None:
    """A message naming a required proposition that the avoided cells cut off from the start."""
    def reaches(prop: str, blocked: frozenset[str]) -> bool:
        seen = index.reachable(start, blocked)
        return bool(seen[[index.position[c] for c in index.cells_with.get(prop, ())]].any())

    avoid = avoided(task)
    for prop in sorted(required(task)):
        if not reaches(prop, NO_PROPS):
            return f"{prop} is not reachable from {where}"
        if not reaches(prop, avoid):
            culprits = [a for a in sorted(avoid) if not reaches(prop, frozenset((a,)))]
            return (f"{prop} is never reachable from {where} without entering "
                    f"{' or '.join(culprits or sorted(avoid))}")
    return None


def _describe_cell(index: MapIndex, cell: int) -> str:
    name = index.landmark[cell]
    return f"cell {cell} ({name})" if name else f"cell {cell}"


def _landmarks(index: MapIndex, cells: list[int]) -> list[str]:
    """Landmark names of the path's landmark cells in order, consecutive repeats collapsed."""
    names: list[str] = []
    for c in cells:
        name = index.landmark[c]
        if name and (not names or names[-1] != name):
            names.append(name)
    return names
