"""Cheapest lassos for infinite-trace tasks: a prefix from the start, then a cycle flown again
and again, minimising prefix + weight x cycle (metres), as Büchi-product planners do
(P-MAS-TG, ltl_automaton_core), but with the automaton built lazily from progression
(``ltl.lasso_steps``) and never up front.

The product's nodes are (key cell, obligations, counter): obligations are the NNF formulas that
must hold from the current state on, the counter is the degeneralised Büchi bookkeeping of
``ltl.acceptance_step``. A lasso is a path to a node u, then a cycle from u back to u through an
accepting step. Forward Dijkstra gives the cheapest prefix to every reachable node; each node
with an accepting step, taken in order of its prefix cost, gets its cheapest cycle by a Dijkstra
on the reversed product, until no node left can beat the best lasso (a cycle costs >= 0).

Key cells keep the product small. A formula without X cannot tell one state from a repetition
of it (LTL without X is stutter-invariant), and a cell whose label has none of the formula's
propositions reads as the empty state. So the search moves between key cells only: the start
and the cells labelled with the formula's propositions. A move goes to an adjacent key cell, or
through unlabelled cells (read as one empty state) to any key cell, at the length of the
shortest such path; a hover stays (the cycle of a task met by staying: it is flown as a finite
mission ending there); and a move to the nearest unlabelled neighbour stays there forever
(``G (a -> F b)`` far from any a). With X every cell is a key cell and the moves are the map's
edges and hovers. The moves' concrete cells are rebuilt only for the lasso returned.
"""
from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from . import ltl
from .budget import SearchCut

if TYPE_CHECKING:
    from .budget import Budget
    from .planner import MapIndex

EMPTY: frozenset[str] = frozenset()
TINY = 1e-9  # metres standing for a 0 m move in scipy's graphs, which drop explicit zeros


@dataclass(frozen=True)
class Move:
    """A move from a key: to key `target` at `cost` metres, through unlabelled cells (read as
    one empty state) when `via_empty`; `cells` are the concrete cells after the source."""
    target: int
    cost: float
    via_empty: bool
    cells: tuple[int, ...]


@dataclass
class KeyGraph:
    """The states a lasso search moves between: key `cells` (index = key id), their letters
    (labels cut to the formula's propositions) and moves; `start` is the start's key id."""
    cells: list[int]
    letters: list[frozenset[str]]
    moves: list[list[Move]]
    start: int
    index: "MapIndex | None" = None  # the map (None for label_keys)
    stutter: bool = False  # moves skip unlabelled cells: hovers may be dropped from a plan

    def length(self, a: int, b: int) -> float:
        """Metres of the map edge between two cells."""
        return dict(self.index.moves[a])[b]


@dataclass
class Lasso:
    """prefix: cells from the start to the cycle's first cell; cycle: one lap's cells, first
    cell first ([] when the task is met by staying at the prefix's last cell)."""
    prefix: list[int]
    cycle: list[int]
    prefix_cost: float
    cycle_cost: float
    optimal: bool
    expansions: int


# --------------------------------------------------------------------------- key graphs

def map_keys(index: "MapIndex", relevant: frozenset[str], start: int,
             stutter: bool) -> KeyGraph:
    """The key graph of a map for a formula over `relevant` (cached on the index)."""
    cache_key = (relevant, start, stutter)
    found = index.key_graphs.get(cache_key)
    if found is None:
        found = _map_keys(index, relevant, start) if stutter else _every_cell(index, relevant,
                                                                             start)
        if len(index.key_graphs) >= 64:
            index.key_graphs.pop(next(iter(index.key_graphs)))
        index.key_graphs[cache_key] = found
    return found


def _every_cell(index: "MapIndex", relevant: frozenset[str], start: int) -> KeyGraph:
    """Every cell a key, moves along the map's edges plus hovers (formulas with X)."""
    key = index.position
    moves = [[Move(key[c], 0.0, False, (c,))]
             + [Move(key[n], length, False, (n,)) for n, length in index.moves[c]]
             for c in index.cells]
    return KeyGraph(list(index.cells), [index.labels[c] & relevant for c in index.cells], moves,
                    key[start], index)


def _map_keys(index: "MapIndex", relevant: frozenset[str], start: int) -> KeyGraph:
    cells = sorted({c for p in relevant for c in index.cells_with.get(p, ())} | {start})
    key = {c: i for i, c in enumerate(cells)}
    void = len(cells)  # "an unlabelled cell, forever": reads the empty state, only hovers
    via = _paths_through_unlabelled(index, cells)
    moves: list[list[Move]] = []
    for i, c in enumerate(cells):
        here = [Move(i, 0.0, False, (c,))]
        here += [Move(key[n], length, False, (n,)) for n, length in index.moves[c] if n in key]
        here += [Move(j, cost, True, path) for j, (cost, path) in via[i].items()]
        exits = [(length, n) for n, length in index.moves[c] if n not in key]
        if exits:
            length, n = min(exits)
            here.append(Move(void, length, False, (n,)))
        moves.append(here)
    moves.append([Move(void, 0.0, False, ())])
    letters = [index.labels[c] & relevant for c in cells] + [EMPTY]
    return KeyGraph(cells + [-1], letters, moves, key[start], index, stutter=True)


def _paths_through_unlabelled(index: "MapIndex", keys: list[int]
                              ) -> list[dict[int, tuple[float, tuple[int, ...]]]]:
    """For each key, the shortest path to every key whose inner cells are all non-keys (at
    least one): {target key: (metres, cells after the source)}. One Dijkstra from all keys on
    the map's moves (by cell position) where each key is split into a source copy (moves out)
    and a sink copy (moves in), so that no path passes through a key."""
    size, n_keys = len(index.cells), len(keys)
    tail, head, lengths = index.arcs()
    key_id = np.full(size, -1)
    key_id[[index.position[c] for c in keys]] = np.arange(n_keys)
    out_of_key, into_key = key_id[tail] >= 0, key_id[head] >= 0
    free = ~out_of_key & ~into_key
    leaving, entering = out_of_key & ~into_key, ~out_of_key & into_key
    rows = np.concatenate([tail[free], size + key_id[tail[leaving]], tail[entering]])
    cols = np.concatenate([head[free], head[leaving], size + n_keys + key_id[head[entering]]])
    metres = np.concatenate([lengths[free], lengths[leaving], lengths[entering]])
    found: list[dict[int, tuple[float, tuple[int, ...]]]] = [{} for _ in keys]
    if not len(rows):
        return found
    matrix = csr_matrix((np.maximum(metres, TINY), (rows, cols)),
                        shape=(size + 2 * n_keys,) * 2)
    dist, pred = dijkstra(matrix, directed=True, indices=np.arange(size, size + n_keys),
                          return_predecessors=True)
    for i in range(n_keys):
        for j in range(n_keys):
            sink = size + n_keys + j
            if math.isfinite(dist[i, sink]):
                found[i][j] = (float(dist[i, sink]), _unwind_path(index, pred[i], sink, keys[j]))
    return found


def _unwind_path(index: "MapIndex", pred: np.ndarray, sink: int, target: int
                 ) -> tuple[int, ...]:
    """The cells of a path through unlabelled cells to `target`, after its source key."""
    inner = []
    node = int(pred[sink])
    while 0 <= node < len(index.cells):
        inner.append(index.cells[node])
        node = int(pred[node])
    return tuple(reversed(inner)) + (target,)


def label_keys(labels: Iterable[frozenset[str]], first: frozenset[str] | None) -> KeyGraph:
    """Every label of the map one key, each reaching every other at no cost: whether any
    sequence of the map's labels (beginning with `first`, if given) satisfies a task, ignoring
    adjacency and distances."""
    letters = sorted(set(labels), key=sorted)
    if first is not None:
        letters = [first] + [label for label in letters if label != first]
    moves = [[Move(j, 0.0, False, ()) for j in range(len(letters))] for _ in letters]
    return KeyGraph(list(range(len(letters))), letters, moves, 0)


# --------------------------------------------------------------------------- the search

# Tasks whose automata are kept between plans (a task re-planned from a new start).
AUTOMATA_KEPT = 8
_AUTOMATA: dict[ltl.Formula, "_Automaton"] = {}


def _automaton(task: ltl.Formula) -> "_Automaton":
    """The task's automaton, kept for the last few tasks planned (least recently used goes)."""
    found = _AUTOMATA.pop(task, None)
    if found is None:
        found = _Automaton(task)
        if len(_AUTOMATA) >= AUTOMATA_KEPT:
            _AUTOMATA.pop(next(iter(_AUTOMATA)))
    _AUTOMATA[task] = found
    return found


class _Automaton:
    """Obligation sets interned as ints, their steps per letter and the product's transitions
    built from them, cached. `goals` are the task's recurring eventualities (the degeneralised
    Büchi condition's); a set holding any other eventuality is `transient`: it cannot lie on an
    accepting cycle. A step abandoned by a `check` (the deadline) leaves nothing cached."""

    def __init__(self, task: ltl.Formula):
        self.goals = ltl.recurring(task)
        self.once = frozenset(ltl.eventualities(task)) - frozenset(self.goals)
        self.sets: list[frozenset] = []
        self.transient: list[bool] = []
        self._ids: dict[frozenset, int] = {}
        self._steps: dict[tuple[int, frozenset[str]], list[tuple[int, frozenset]]] = {}
        self._transitions: dict[tuple, list[tuple[int, int, bool]]] = {}
        self.initial = self.intern(frozenset((task,)))

    def intern(self, obligations: frozenset) -> int:
        found = self._ids.get(obligations)
        if found is None:
            found = self._ids[obligations] = len(self.sets)
            self.sets.append(obligations)
            self.transient.append(not self.once.isdisjoint(obligations))
        return found

    def steps(self, state: int, letter: frozenset[str], check: ltl.Check
              ) -> list[tuple[int, frozenset]]:
        key = (state, letter)
        found = self._steps.get(key)
        if found is None:
            found = self._steps[key] = [
                (self.intern(following), postponed) for following, postponed
                in ltl.lasso_steps(self.sets[state], letter, check)]
        return found

    def transitions(self, state: int, letter: frozenset[str], counter: int, via_empty: bool,
                    check: ltl.Check) -> list[tuple[int, int, bool]]:
        """A product move's automaton part: (state landed in, counter, accepting), distinct; a
        move through unlabelled cells reads the empty state after the letter."""
        cache_key = (state, letter, counter, via_empty)
        found = self._transitions.get(cache_key)
        if found is None:
            found = []
            for after, postponed in self.steps(state, letter, check):
                for landed, later in (self.steps(after, EMPTY, check) if via_empty
                                      else ((after, postponed),)):
                    nxt, accepting = ltl.acceptance_step(counter, postponed & later, self.goals)
                    found.append((landed, nxt, accepting))
            found = self._transitions[cache_key] = list(dict.fromkeys(found))
        return found


Node = tuple[int, int, int]  # (key, obligations id, counter)
Edge = tuple[int, bool, Move]  # (target node, accepting, move)
TABLE_ENTRIES = 1 << 21  # distances computed in one batch of Dijkstra runs


class _Product:
    """The product of a key graph and a task's automaton, explored from the start by Dijkstra
    within the budget. Nodes are numbered in the order they are reached; `out` keeps every
    settled node's edges, `prefix_cost` the metres from the start to every settled node."""

    def __init__(self, keys: KeyGraph, automaton: _Automaton, check: ltl.Check):
        self.keys = keys
        self.automaton = automaton
        self.check = check
        self.nodes: list[Node] = []
        self._ids: dict[Node, int] = {}
        self.out: dict[int, list[Edge]] = {}
        self.prefix_cost: dict[int, float] = {}
        self.parent: dict[int, int | None] = {}

    def number(self, node: Node) -> int:
        found = self._ids.get(node)
        if found is None:
            found = self._ids[node] = len(self.nodes)
            self.nodes.append(node)
        return found

    def explore(self, budget: "Budget") -> None:
        """Dijkstra from the start; stops early (budget.exhausted says why) when the budget is
        spent, leaving the cheaper part of the product explored."""
        number, transitions, check = self.number, self.automaton.transitions, self.check
        letters, key_moves, nodes = self.keys.letters, self.keys.moves, self.nodes
        first = number((self.keys.start, self.automaton.initial, 0))
        cost, parent = {first: 0.0}, {first: None}
        queue = [(0.0, first)]
        while queue:
            g, node = heapq.heappop(queue)
            if node in self.prefix_cost:
                continue
            if not budget.spend():
                break
            key, state, counter = nodes[node]
            letter = letters[key]
            try:
                edges = [(number((move.target, landed, nxt)), accepting, move)
                         for move in key_moves[key]
                         for landed, nxt, accepting in transitions(state, letter, counter,
                                                                   move.via_empty, check)]
            except SearchCut:
                break
            self.prefix_cost[node] = g
            self.parent[node] = parent[node]
            self.out[node] = edges
            for target, _, move in edges:
                total = g + move.cost
                if total < cost.get(target, math.inf):
                    cost[target] = total
                    parent[target] = node
                    heapq.heappush(queue, (total, target))

    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[Move]]:
        """Every edge out of a settled node as arrays: sources, targets, metres, accepting,
        and the moves (a list, in the same order)."""
        sources = np.repeat(np.fromiter(self.out, dtype=np.int64, count=len(self.out)),
                            [len(edges) for edges in self.out.values()])
        flat = [edge for edges in self.out.values() for edge in edges]
        targets = np.fromiter((t for t, _, _ in flat), dtype=np.int64, count=len(flat))
        metres = np.fromiter((m.cost for _, _, m in flat), dtype=float, count=len(flat))
        accepting = np.fromiter((a for _, a, _ in flat), dtype=bool, count=len(flat))
        return sources, targets, metres, accepting, [m for _, _, m in flat]

    def moves(self, nodes: Sequence[int]) -> list[Move]:
        """The cheapest moves along a path of nodes."""
        return [min((move for target, _, move in self.out[a] if target == b),
                    key=lambda move: move.cost) for a, b in itertools.pairwise(nodes)]


class _Laps:
    """Distances inside the part of an explored product where accepting cycles can lie: the
    settled nodes of non-transient automaton states that share a strongly connected component
    with an accepting step. Nodes are renumbered 0..n-1 (`nodes` maps back); `steps` are the
    accepting steps inside one component; distances come from scipy Dijkstra runs."""

    def __init__(self, product: _Product):
        size = len(product.nodes)
        sources, targets, metres, accepting, moves = product.edges()
        prefix = np.full(size, math.inf)
        prefix[np.fromiter(product.prefix_cost, dtype=np.int64)] = list(
            product.prefix_cost.values())
        states = np.fromiter((s for _, s, _ in product.nodes), dtype=np.int64, count=size)
        eligible = np.isfinite(prefix) & ~np.array(product.automaton.transient, dtype=bool)[states]
        inner = eligible[sources] & eligible[targets]
        component = _components(size, sources[inner], targets[inner])
        steps = np.flatnonzero(inner & accepting & (component[sources] == component[targets]))
        kept = eligible & np.isin(component, component[sources[steps]])
        self.nodes = np.flatnonzero(kept).tolist()
        local = np.full(size, -1, dtype=np.int64)
        local[self.nodes] = np.arange(len(self.nodes))
        self.steps = [(int(local[sources[i]]), int(local[targets[i]]), float(metres[i]), moves[i])
                      for i in steps.tolist()]
        within = kept[sources] & kept[targets] & (sources != targets)
        self.matrix = _matrix(len(self.nodes), local[sources[within]], local[targets[within]],
                              metres[within])
        self.transposed = self.matrix.T.tocsr()
        self.prefix = prefix[self.nodes]
        # the cheapest prefix into each node's component: a lower bound for any lap there
        ours = component[self.nodes]
        nearest = np.full(size, math.inf)
        np.minimum.at(nearest, ours, self.prefix)
        self.nearest = nearest[ours].tolist()
        self._to: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._from: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def batch(self) -> int:
        """Sources per batch of Dijkstra runs, so that a batch's table stays small."""
        return max(1, TABLE_ENTRIES // max(len(self.nodes), 1))

    def distances_back(self, pairs: Sequence[tuple[int, int]]) -> list[float]:
        """d(y, x) for each (x, y), by one batch of runs on the reversed edges."""
        sources = sorted({x for x, _ in pairs})
        table = dijkstra(self.transposed, indices=sources)
        row = {x: i for i, x in enumerate(sources)}
        return [float(table[row[x], y]) for x, y in pairs]

    def to(self, x: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances from every node to x, and each node's next node on its way there."""
        if x not in self._to:
            self._to[x] = dijkstra(self.transposed, indices=x, return_predecessors=True)
        return self._to[x]

    def away(self, y: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances from y to every node, and each node's previous node on the way."""
        if y not in self._from:
            self._from[y] = dijkstra(self.matrix, indices=y, return_predecessors=True)
        return self._from[y]


def _components(size: int, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The strongly connected component of each of `size` nodes over the given edges."""
    matrix = csr_matrix((np.ones(len(sources)), (sources, targets)), shape=(size, size))
    return connected_components(matrix, directed=True, connection="strong")[1]


def _matrix(size: int, rows: np.ndarray, cols: np.ndarray, metres: np.ndarray) -> csr_matrix:
    """A sparse matrix of metres from edges, the shortest of each pair's (scipy would add up
    repeated entries)."""
    order = np.lexsort((metres, cols, rows))
    rows, cols, metres = rows[order], cols[order], metres[order]
    first = np.ones(len(rows), dtype=bool)
    first[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
    return csr_matrix((np.maximum(metres[first], TINY), (rows[first], cols[first])),
                      shape=(size, size))


def cheapest_lasso(keys: KeyGraph, task: ltl.Formula, weight: float,
                   budget: "Budget") -> Lasso | None:
    """The lasso minimising prefix + weight x cycle for the NNF `task`, or None when there is
    none (then `budget.exhausted` says whether the search was cut short).

    The product is explored from the start by Dijkstra (in Python: it builds the automaton as
    it goes, checking the deadline inside each step), which gives every node's prefix cost g.
    A lasso enters its cycle at some node z: prefix g(z), then z -> x, an accepting step
    x -> y, y -> z, inside one strongly connected component of non-transient states. The
    steps are taken in order of a lower bound, min g over the component + weight x (step +
    d(y, x)) (distances to batches of x from scipy Dijkstra runs), and for each the entry z
    minimising g(z) + weight x (d(z, x) + step + d(y, z)), until no step left can beat the
    best lasso. A search cut short by the budget answers from the part it explored (then the
    lasso is not `optimal`)."""
    product = _Product(keys, _automaton(task), budget.check)
    product.explore(budget)
    laps = _Laps(product)
    best = _best_lap(laps, weight, budget)
    if best is None:
        return None
    z, x, y, step = best
    entry = laps.nodes[z]
    prefix_nodes = _walk(product.parent, entry, None)[-2::-1]
    into_x = [laps.nodes[n] for n in _walk(laps.to(x)[1].tolist(), z, x)]
    out_of_y = [laps.nodes[n] for n in _walk(laps.away(y)[1].tolist(), z, y)[::-1]]
    cycle_moves = product.moves(into_x) + [step] + product.moves(out_of_y)
    prefix = _cells(keys, keys.start, product.moves(prefix_nodes))
    cycle = _cells(keys, product.nodes[entry][0], cycle_moves, prefix[-1])[:-1]
    cycle_cost = sum(move.cost for move in cycle_moves)
    if keys.stutter:
        prefix, cycle = _collapse(prefix), _collapse(cycle)
        if len(cycle) > 1 and cycle[-1] == cycle[0]:
            cycle = cycle[:-1]
    prefix, cycle, saved = _enter_early(keys, prefix, cycle)
    if len(set(cycle)) <= 1:  # staying in one cell: a finite mission ending there
        cycle, cycle_cost = [], 0.0
    return Lasso(prefix, cycle, product.prefix_cost[entry] - saved, cycle_cost,
                 not budget.exhausted, budget.expansions)


def _best_lap(laps: _Laps, weight: float, budget: "Budget") -> tuple[int, int, int, Move] | None:
    """(entry z, step source x, step target y, step move) of the cheapest lasso, in `laps`'
    node numbers, or None. Steps are bounded first by min g + weight x step, then, in batches
    of that order, by min g + weight x (step + d(y, x)); a step is evaluated exactly when its
    refined bound is below every bound left. Past the deadline the best lasso found so far is
    kept."""
    rough = sorted((laps.nearest[x] + weight * length, i)
                   for i, (x, _, length, _) in enumerate(laps.steps))
    refined: list[tuple[float, int]] = []
    best: tuple[float, tuple[int, int, int, Move]] | None = None
    done = 0
    while done < len(rough) or refined:
        next_rough = rough[done][0] if done < len(rough) else math.inf
        if refined and refined[0][0] <= next_rough:
            bound, i = heapq.heappop(refined)
            if best is not None and (bound >= best[0] or budget.out_of_time()):
                break
            x, y, length, move = laps.steps[i]
            lap = laps.to(x)[0] + length + laps.away(y)[0]
            totals = np.where(np.isfinite(lap), laps.prefix + weight * lap, np.inf)
            z = int(np.argmin(totals))
            if math.isfinite(totals[z]) and (best is None or totals[z] < best[0]):
                best = (float(totals[z]), (z, x, y, move))
            continue
        if best is not None and next_rough >= best[0]:
            break
        chunk = [i for _, i in rough[done:done + laps.batch()]]
        done += len(chunk)
        pairs = [laps.steps[i][:2] for i in chunk]
        for i, back in zip(chunk, laps.distances_back(pairs)):
            if math.isfinite(back):
                x, _, length, _ = laps.steps[i]
                heapq.heappush(refined, (laps.nearest[x] + weight * (length + back), i))
    return None if best is None else best[1]


def _walk(predecessors, start: int, end: int | None) -> list[int]:
    """Nodes from `start`, each followed by its predecessor, up to `end` (both included)."""
    nodes = [start]
    while nodes[-1] != end:
        nodes.append(predecessors[nodes[-1]])
    return nodes


def _enter_early(keys: KeyGraph, prefix: list[int], cycle: list[int]
                 ) -> tuple[list[int], list[int], float]:
    """Join the cycle where the prefix's way in first runs along it: while the prefix's last
    step repeats the cycle's last step (a shared way into the cycle's first cell), enter one
    cell earlier. The trace flown is the same cell for cell; the prefix is shorter (the search
    enters cycles at key cells only). Returns (prefix, cycle, metres saved)."""
    saved = 0.0
    while len(cycle) > 1 and len(prefix) > 1 and prefix[-2] == cycle[-1] != prefix[-1]:
        saved += keys.length(prefix[-2], prefix[-1])
        prefix = prefix[:-1]
        cycle = cycle[-1:] + cycle[:-1]
    return prefix, cycle, saved


def _cells(keys: KeyGraph, key: int, moves: Sequence[Move], here: int | None = None) -> list[int]:
    """The concrete cells of a run of moves from `key` (`here`: the cell standing for it)."""
    cells = [keys.cells[key] if here is None else here]
    for move in moves:
        cells.extend(move.cells or cells[-1:])
    return cells


def _collapse(cells: list[int]) -> list[int]:
    """Consecutive repeats (hovers) removed: without X they change nothing."""
    return [c for i, c in enumerate(cells) if i == 0 or c != cells[i - 1]]
