"""The mission patterns people ask robots for, as LTL over landmark propositions, and traces
that satisfy or break them.

The families are those of the robotic mission specification patterns (Menghi, Tsigkanos,
Pelliccione, Ghezzi, Berger, "Specification Patterns for Robotic Missions", TSE 2019): visits
(any order, sequenced, ordered, strictly ordered), patrolling, avoidance (global, past, future,
restricted to at most / at least / exactly n visits) and reactions (delayed, prompt, bound
delay, wait); and the forms a flight adds: choice, reaching versus ending at ("land at"),
staying within a place, and starting at one.

A formula here is a hypothesis, never a label: the annotator phrases an intent built from these
families, `traces` samples trajectories that satisfy it and trajectories that break each of its
constraints, and training rewards a parse by those trajectories. The same families, instantiated
over the landmarks an instruction names, are proposed to the training search (`proposals`), where
they still have to earn their reward from the trajectories.

Visits are counted as maximal blocks of states at the landmark: "twice" means being there,
leaving, and coming back. Implication and equivalence are written with ! | & (the decoder's
operators), so every formula here is in the parser's output language.
"""
from __future__ import annotations

import itertools
import random
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable, Mapping, Sequence

from ltl_planner_node import ltl

Formula = ltl.Formula
MAX_COUNT = 5
"""Restricted-avoidance counts go from 1 to this ("at most five times")."""


def _f(x: Formula) -> Formula:
    return ("F", x)


def _g(x: Formula) -> Formula:
    return ("G", x)


def _not(x: Formula) -> Formula:
    return ("!", x)


def _and(*xs: Formula) -> Formula:
    out = xs[0]
    for x in xs[1:]:
        out = ("&", out, x)
    return out


def _or(*xs: Formula) -> Formula:
    out = xs[0]
    for x in xs[1:]:
        out = ("|", out, x)
    return out


def _until(a: Formula, b: Formula) -> Formula:
    return ("U", a, b)


def _implies(a: Formula, b: Formula) -> Formula:
    return _or(_not(a), b)


# --------------------------------------------------------------------------- the families

def visit(ps: Sequence[str]) -> Formula:
    """Visit every one, in any order: F a & F b & ..."""
    return _and(*(_f(p) for p in ps))


def sequenced_visit(ps: Sequence[str]) -> Formula:
    """Visit them in this order (others may come in between): F (a & F (b & F c))."""
    out: Formula = _f(ps[-1])
    for p in reversed(ps[:-1]):
        out = _f(_and(p, out))
    return out


def ordered_visit(ps: Sequence[str]) -> Formula:
    """In this order, and none before the one it follows: (!b U a) & (!c U b) & F c."""
    return _and(*(_until(_not(b), a) for a, b in zip(ps, ps[1:])), _f(ps[-1]))


def strictly_ordered_visit(ps: Sequence[str]) -> Formula:
    """Ordered, and none visited again before the next one: + !a U (a U (!a U b))."""
    once = [_until(_not(a), _until(a, _until(_not(a), b))) for a, b in zip(ps, ps[1:])]
    return _and(ordered_visit(ps), *once)


def patrolling(ps: Sequence[str]) -> Formula:
    """Keep visiting every one: G F a & G F b."""
    return _and(*(_g(_f(p)) for p in ps))


def global_avoidance(ps: Sequence[str]) -> Formula:
    """Never at any of them: G !a & G !b."""
    return _and(*(_g(_not(p)) for p in ps))


def choice(ps: Sequence[str]) -> Formula:
    """Visit one of them: F a | F b."""
    return _or(*(_f(p) for p in ps))


def end_at(p: str) -> Formula:
    """Finish the flight there (land at): F G a."""
    return _f(_g(p))


def stay(p: str) -> Formula:
    """Never leave it: G a."""
    return _g(p)


def at_least(a: str, n: int) -> Formula:
    """At least n separate visits: F (a & F (!a & F (a & ...)))."""
    out: Formula = _f(a)
    for _ in range(n - 1):
        out = _f(_and(a, _f(_and(_not(a), out))))
    return out


def at_most(a: str, n: int) -> Formula:
    """At most n separate visits: not n + 1 of them."""
    return _not(at_least(a, n + 1))


def exactly(a: str, n: int) -> Formula:
    """Exactly n separate visits: !a U (a & (a U (!a & ...))), the last one left for good or
    held to the end."""
    out: Formula = _until(_not(a), _and(a, _or(_until(a, _g(_not(a))), _g(a))))
    for _ in range(n - 1):
        out = _until(_not(a), _and(a, _until(a, _and(_not(a), out))))
    return out


def past_avoidance(a: str, b: str) -> Formula:
    """Not a until b has been visited: !a U b."""
    return _until(_not(a), b)


def future_avoidance(a: str, b: str) -> Formula:
    """Once at a, never at b from then on: G (a -> G !b), the catalogue's form (with X G !b a
    flight ending at a would break it, X being strong at a finite trace's end)."""
    return _g(_implies(a, _g(_not(b))))


def delayed_reaction(a: str, b: str) -> Formula:
    """Every time at a, b some time later: G (a -> F b)."""
    return _g(_implies(a, _f(b)))


def prompt_reaction(a: str, b: str) -> Formula:
    """Every time at a, at b right next: G (a -> X b)."""
    return _g(_implies(a, ("X", b)))


def bound_delay(a: str, b: str) -> Formula:
    """At b next exactly when at a now: G (a <-> X b)."""
    return _g(_or(_and(a, ("X", b)), _and(_not(a), _not(("X", b)))))


def wait(a: str, b: str) -> Formula:
    """Stay at a until b: a U b."""
    return _until(a, b)


def landing_route(ps: Sequence[str]) -> Formula:
    """A sequence whose last stop is where the flight ends: F (a & F (b & F G c))."""
    out: Formula = end_at(ps[-1])
    for p in reversed(ps[:-1]):
        out = _f(_and(p, out))
    return out


# --------------------------------------------------------------------------- their English
# Each family's read-back, given the display names of its landmarks in the builder's order.

def _counted(bound: str) -> Callable[[str, int], str]:
    """The read-back of a count family: "visit A at least 3 times", "... exactly once"."""
    def say(a: str, n: int) -> str:
        times = {1: "once", 2: "twice"}.get(n, f"{n} times")
        return f"visit {a} {bound} {times}"
    return say


def _then(names: Sequence[str]) -> str:
    return "go to " + ", then ".join(names)


def _say_visit(names: Sequence[str]) -> str:
    return f"go to {names[0]}" if len(names) == 1 else \
        f"visit {ltl.english_list(names)}, in any order"


def _say_ordered(names: Sequence[str]) -> str:
    """Each not before the one before it, said from the last back: "go to C, but not before
    B, nor to B before A"."""
    if len(names) == 1:
        return f"go to {names[0]}"
    pairs = list(zip(names, names[1:]))[::-1]
    return f"go to {pairs[0][1]}, but not before {pairs[0][0]}" + "".join(
        f", nor to {b} before {a}" for a, b in pairs[1:])


def _say_strictly_ordered(names: Sequence[str]) -> str:
    if len(names) == 1:
        return f"go to {names[0]}"
    if len(names) == 2:
        return (f"{_then(names)}, without going to {names[1]} first or back to {names[0]} in "
                "between")
    return (f"{_then(names)}, without going to any of them before the one before it, or back "
            "to one before reaching the next")


def _say_landing_route(names: Sequence[str]) -> str:
    last = f"end at {names[-1]}"
    return f"{_then(names[:-1])}, then {last}" if len(names) > 1 else last


ORDER_FAMILIES = ("sequenced_visit", "ordered_visit", "strictly_ordered_visit")
"""The families whose formula depends on the order of their list."""


def spoken_orders(ps: Sequence[str]) -> list[list[str]]:
    """The visit orders English may mean by a list named in the order ps (grammar's
    `REORDERED`): as named, back to front, the one named last flown first or between two others
    ("B, then C, but start with A"; "A then C, and B in between"), the one named first flown
    last ("C last; before it A, then B"), the first two swapped ("not B before A or C before
    B, and ..."). For three landmarks that is every order; for five, 8 of 120, so that the
    search is offered these without every permutation."""
    ps = list(ps)
    orders = [ps, ps[::-1]]
    if len(ps) > 2:
        *head, last = ps
        orders += [head[:i] + [last] + head[i:] for i in range(len(head))]
        orders += [ps[1:] + ps[:1], ps[1::-1] + ps[2:]]
    unique: list[list[str]] = []
    for order in orders:
        if order not in unique:
            unique.append(order)
    return unique


@dataclass(frozen=True)
class Family:
    """A pattern family: how many landmarks it takes ('list': 1-5, 'pair': 2, 'one': 1,
    'count': one landmark and a count), its formula, and its read-back (`say`, called as
    `build` is, with the landmarks' display names for the propositions)."""

    name: str
    takes: str
    build: Callable[..., Formula]
    say: Callable[..., str]

    def instances(self, ps: Sequence[str]) -> list[Formula]:
        """The family over the given landmarks: lists in the order given and reversed (an
        order family's in each of `spoken_orders`), the first two as a pair both ways, counts
        1..MAX_COUNT of the first landmark. A list is also taken back to front because English
        names the later stop first as often as not ("B, but not before A", "B only after A"):
        in the order named only, the training search was never offered the ordered visit of
        such a phrasing, and the model learned the best-rewarded reading it was offered (the
        sequence, or `!b U a`)."""
        if self.takes == "list" and self.name in ORDER_FAMILIES:
            return [self.build(order) for order in spoken_orders(ps)]
        if self.takes == "list":
            return [self.build(ps)] + ([self.build(ps[::-1])] if len(ps) > 1 else [])
        if self.takes == "pair":
            return [self.build(a, b) for a, b in itertools.permutations(ps[:2], 2)]
        if self.takes == "count":
            return [self.build(ps[0], n) for n in range(1, MAX_COUNT + 1)]
        return [self.build(p) for p in ps[:3]]

    def arguments(self, props: Sequence[str]) -> list[list[tuple]]:
        """Every way to build the family over exactly these landmarks, as build's arguments,
        in groups that rename one another (every order of a list; each count apart)."""
        orders = [tuple(order) for order in itertools.permutations(props)]
        if self.takes == "list":
            return [[(order,) for order in orders]]
        if self.takes == "pair":
            return [orders] if len(props) == 2 else []
        if len(props) != 1:
            return []
        if self.takes == "count":
            return [[(props[0], n)] for n in range(1, MAX_COUNT + 1)]
        return [[(props[0],)]]


FAMILIES: dict[str, Family] = {f.name: f for f in (
    Family("visit", "list", visit, _say_visit),
    Family("sequenced_visit", "list", sequenced_visit, _then),
    Family("ordered_visit", "list", ordered_visit, _say_ordered),
    Family("strictly_ordered_visit", "list", strictly_ordered_visit, _say_strictly_ordered),
    Family("patrolling", "list", patrolling,
           lambda names: f"patrol {ltl.english_list(names)}"),
    Family("global_avoidance", "list", global_avoidance,
           lambda names: f"never fly over {ltl.english_list(names, 'or')}"),
    Family("choice", "list", choice, lambda names: f"go to {ltl.english_list(names, 'or')}"),
    Family("end_at", "one", end_at, lambda a: f"end at {a}"),
    Family("stay", "one", stay, lambda a: f"stay at {a} the whole time"),
    Family("lower_restricted_avoidance", "count", at_least, _counted("at least")),
    Family("upper_restricted_avoidance", "count", at_most, _counted("at most")),
    Family("exact_restricted_avoidance", "count", exactly, _counted("exactly")),
    Family("past_avoidance", "pair", past_avoidance,
           lambda a, b: f"keep out of {a} until you have been to {b}"),
    Family("future_avoidance", "pair", future_avoidance,
           lambda a, b: f"once you have been to {a}, never go to {b}"),
    Family("delayed_reaction", "pair", delayed_reaction,
           lambda a, b: f"every time you are at {a}, go to {b} afterwards"),
    Family("prompt_reaction", "pair", prompt_reaction,
           lambda a, b: f"every time you are at {a}, go straight to {b} next"),
    Family("bound_delay", "pair", bound_delay,
           lambda a, b: (f"every time you are at {a}, go straight to {b} next, and come to {b}"
                         f" only straight from {a}")),
    Family("wait", "pair", wait, lambda a, b: f"stay at {a} until you go to {b}"),
)}

READ_BACK: tuple[Family, ...] = (
    *FAMILIES.values(), Family("landing_route", "list", landing_route, _say_landing_route))
"""What the read-back recognises, first match first (F a is a visit before it is a choice or
a count of one): the families, and the grammar's route whose last stop is a landing. The
start, avoidance and avoid-until compositions are read by `ltl.describe` around these."""
MAX_READ_LANDMARKS = 5
"""Tasks over more landmarks than this are read operator by operator (no family takes more)."""


def proposals(mentioned: Sequence[str], max_tokens: int) -> list[str]:
    """Every family over the named landmarks (`Family.instances`: lists in the order named and
    reversed), and every family and the landing route over all but the one or two said last
    or first with those avoided ("..., but avoid C", "avoid C and D. ..."); with the first said
    a start, with the last an end. As postfix within max_tokens: the training search's hypotheses,
    each still to be rewarded by the trajectories. With only visits, sequences and orders
    proposed with an avoidance, the search never met a reaction, count or wait with its avoid
    clause (half the annotator's instructions of those families), and no reading it was
    offered earned a reward there (the best one's mean 0.03 or less per family, main 18cb34c,
    seed-77 data)."""
    if not mentioned:
        return []
    out: set[Formula] = set()
    for family in FAMILIES.values():
        out.update(family.instances(mentioned))
    if len(mentioned) > 1:
        for k in range(1, min(2, len(mentioned) - 1) + 1):
            for head, avoided in ((mentioned[:-k], mentioned[-k:]),
                                  (mentioned[k:], mentioned[:k])):
                tasks = [task for family in FAMILIES.values()
                         if family.name != "global_avoidance" for task in family.instances(head)]
                out.update(_and(task, global_avoidance(avoided))
                           for task in tasks + [landing_route(head)])
        for build in (visit, sequenced_visit, ordered_visit):
            out.add(_and(mentioned[0], build(mentioned[1:])))
        out.add(landing_route(mentioned))
    postfixes = (ltl.to_postfix(f) for f in out)
    return sorted(p for p in postfixes if len(p.split()) <= max_tokens)


# --------------------------------------------------------------------------- read-back

def readback(f: Formula, names: Mapping[str, str] | None = None) -> str:
    """The read-back of a parse (/ltl/result and its alternatives, ltl-parse, bringup
    --confirm): the families and their compositions said as a person would (`phrase`), the
    rest read operator by operator (`ltl.describe`)."""
    return ltl.describe(f, names, phrase)


def phrase(f: Formula, name: Callable[[str], str]) -> str | None:
    """The reading of a task that `recognise` finds, with name giving the landmarks' names."""
    found = recognise(f)
    if found is None:
        return None
    family, args = found
    return family.say(*(tuple(map(name, a)) if isinstance(a, tuple) else
                        name(a) if isinstance(a, str) else a for a in args))


@lru_cache(maxsize=1 << 12)
def recognise(f: Formula) -> tuple[Family, tuple] | None:
    """The first of READ_BACK, with its arguments, whose builder over f's own landmarks writes
    f up to `ltl.simplify` (the same LTLf meaning) and `ltl.nnf` (the same infinite-trace
    meaning): so the family's reading is true whichever semantics the task is flown under.
    Only families whose formula has f's operators are built, in every order of the landmarks."""
    # the landmarks in the order f names them, so that a visit in any order is said in it
    props = list(dict.fromkeys(t for t in ltl.to_postfix(f).split() if ltl.is_proposition(t)))
    if not 0 < len(props) <= MAX_READ_LANDMARKS:
        return None
    meaning, shape = _meaning(f), _shape(f)
    for i, family in enumerate(READ_BACK):
        for j, group in enumerate(family.arguments(props)):
            if _template_shape(i, len(props), j) != shape:
                continue
            for args in group:
                if _meaning(family.build(*args)) == meaning:
                    return family, args
    return None


def _meaning(f: Formula) -> tuple[Formula, Formula]:
    return ltl.simplify(f), ltl.nnf(f)


def _shape(f: Formula) -> tuple[str, ...]:
    """The operators of f's simplified form, landmarks left out: the same for a formula and
    its landmarks renamed (simplify only compares and sorts), so a family of another shape
    cannot write f over any order of its landmarks."""
    return tuple(sorted(t for t in ltl.to_postfix(ltl.simplify(f)).split()
                        if not ltl.is_proposition(t)))


@lru_cache(maxsize=None)
def _template_shape(family: int, n_props: int, group: int) -> tuple[str, ...]:
    """The shape of READ_BACK[family] over n placeholder landmarks, argument group `group`."""
    placeholders = [f"{ltl.PROPOSITION_PREFIX}{i}" for i in range(n_props)]
    return _shape(READ_BACK[family].build(*READ_BACK[family].arguments(placeholders)[group][0]))


# --------------------------------------------------------------------------- traces

OTHER = "at_somewhere_else"
"""A landmark no instruction names: traces pass it as a real flight passes unnamed places."""


def _letters(props: Sequence[str], pairs: bool) -> list[frozenset[str]]:
    """One landmark at a time (or none, or the unnamed one); with pairs, two at once and all
    of them at once too."""
    out = [frozenset((p,)) for p in (*props, OTHER)] + [frozenset()]
    if pairs:
        out += [frozenset(pair) for pair in itertools.combinations(props, 2)]
        out += [frozenset(props)] if len(props) > 2 else []
    return out


def _size(f: Formula) -> int:
    return 1 if isinstance(f, str) else 1 + sum(_size(a) for a in f[1:])


def satisfying_trace(rng: random.Random, f: Formula, letters: Sequence[frozenset[str]],
                     max_length: int = 24, tries: int = 8) -> list[frozenset[str]] | None:
    """A random trace that satisfies f, found by a walk that prefers letters whose
    progression is smaller (closer to done) and never takes one that progresses to false."""
    for _ in range(tries):
        g, trace = ltl.simplify(f), []
        for _ in range(max_length):
            options = [(letter, ltl.progress(g, letter)) for letter in letters]
            options = [(letter, h) for letter, h in options if h != ltl.FALSE]
            if not options:
                break
            ends = [letter for letter, _ in options if ltl.holds_at_end(g, letter)]
            if ends and rng.random() < 0.35:
                return trace + [rng.choice(ends)]
            weights = [1.0 / (1 + _size(h)) ** 2 for _, h in options]
            letter, g = rng.choices(options, weights=weights)[0]
            trace.append(letter)
        if trace and ltl.accepts(f, trace):
            return trace
    return None


def _mutations(rng: random.Random, trace: Sequence[frozenset[str]],
               letters: Sequence[frozenset[str]], n: int) -> list[list[frozenset[str]]]:
    """One-edit neighbours of a trace: a letter inserted, dropped, replaced, two swapped, the
    trace cut short or extended."""
    out = []
    for _ in range(n):
        t = list(trace)
        kind = rng.randrange(6)
        i = rng.randrange(len(t) + (1 if kind in (0, 5) else 0))
        if kind == 0:
            t.insert(i, rng.choice(letters))
        elif kind == 1 and len(t) > 1:
            del t[i]
        elif kind == 2:
            t[i] = rng.choice(letters)
        elif kind == 3 and len(t) > 1:
            j = min(i + 1, len(t) - 1)
            t[i], t[j] = t[j], t[i]
        elif kind == 4 and len(t) > 1:
            t = t[:max(1, i)]
        else:
            t.append(rng.choice(letters))
        out.append(t)
    return out


Trace = tuple[frozenset[str], ...]


@dataclass(frozen=True)
class Lasso:
    """An infinite trajectory: the prefix, then the cycle again and again (a patrol)."""

    prefix: Trace
    cycle: Trace


def _canonical(trajectory: "Trace | Lasso") -> tuple:
    """A sort key that is the same in every process (a frozenset's repr follows the string
    hash seed, so sorting by it made a seeded annotator write different data each run)."""
    if isinstance(trajectory, Lasso):
        return (_canonical(trajectory.prefix), _canonical(trajectory.cycle))
    return tuple(tuple(sorted(letter)) for letter in trajectory)


def holds(f: Formula, trajectory: "Trace | Lasso") -> bool:
    """Whether a trajectory is a run of f (`ltl.is_run`): a finite trace under LTLf and never
    of a recurrence, a lasso under infinite-trace LTL."""
    if isinstance(trajectory, Lasso):
        return ltl.is_run(f, trajectory.prefix, trajectory.cycle)
    return ltl.is_run(f, trajectory)


@dataclass(frozen=True)
class Traces:
    """Trajectories (as landmark-proposition traces) that satisfy a formula, and ones that
    break it: near misses (one edit from a satisfying one) and traces of its negation."""

    positive: tuple["Trace | Lasso", ...]
    negative: tuple["Trace | Lasso", ...]


def _sample(rng: random.Random, f: Formula, props: Sequence[str], n: int,
            p_pair: float) -> set[Trace]:
    """Up to n distinct traces satisfying f, most of them also passing some of its
    landmarks (so that "whenever a, ..." is seen triggered, not only vacuously true)."""
    found: set[Trace] = set()
    for _ in range(2 * n):
        visited = [p for p in props if rng.random() < 0.6]
        goal = ltl.conj(f, *(_f(p) for p in visited)) if rng.random() < 0.7 else f
        t = satisfying_trace(rng, goal, _letters(props, rng.random() < p_pair))
        if t is not None:
            found.add(tuple(t))
        if len(found) >= n:
            break
    return found


def _random_lasso(rng: random.Random, props: Sequence[str],
                  letters: Sequence[frozenset[str]]) -> Lasso:
    """A lasso whose cycle is, most often, a shuffle of some named landmarks with others."""
    prefix = tuple(rng.choice(letters) for _ in range(rng.randint(0, 3)))
    cycle = [frozenset((p,)) for p in props if rng.random() < 0.7]
    cycle += [rng.choice(letters) for _ in range(rng.randint(0 if cycle else 1, 3))]
    rng.shuffle(cycle)
    return Lasso(prefix, tuple(cycle))


def lasso_traces(rng: random.Random, f: Formula, n_positive: int = 8,
                 n_negative: int = 16) -> Traces | None:
    """Positive and negative lassos of a recurrence (patrols, responses): what it means is
    what happens again and again, which no finite trace shows. Random lassos, their near
    misses, the first positive's `faded_lassos` labelled by f, and contrasts for the rivals
    they cannot tell from f (`contrast_traces`, from more random and faded lassos)."""
    props = sorted(ltl.propositions(f))
    letters = _letters(props, False)
    positive: set[Lasso] = set()
    negative: set[Lasso] = set()
    for _ in range(60 * n_positive):
        lasso = _random_lasso(rng, props, letters)
        (positive if holds(f, lasso) else negative).add(lasso)
        if len(positive) >= 3 * n_positive and len(negative) >= 2 * n_negative:
            break
    for lasso in sorted(positive, key=_canonical):  # near misses: one cycle state changed
        cycle = list(lasso.cycle)
        i = rng.randrange(len(cycle))
        near = Lasso(lasso.prefix, tuple(cycle[:i] + [rng.choice(letters)] + cycle[i + 1:]))
        if not holds(f, near):
            negative.add(near)
    if not positive:
        return None
    pos, neg = sorted(positive, key=_canonical), sorted(negative, key=_canonical)
    rng.shuffle(pos)
    rng.shuffle(neg)
    # the first 2 x |props| fadings (the first positive's when its cycle meets every landmark)
    # are kept whatever the rivals (a beam's reading may visit in any order, or ask for a visit
    # to what only triggers a reaction), the others only where a rival needs them
    faded = [(t, holds(f, t)) for lasso in pos[:n_positive] for t in faded_lassos(lasso, props)]
    first = faded[:2 * len(props)]
    kept = [t for t, ok in first if ok and t not in pos[:n_positive]]
    left = [t for t, ok in first if not ok]
    pool_pos = pos[n_positive:] + [t for t, ok in faded if ok]
    pool_neg = neg[n_negative:] + [t for t, ok in faded if not ok]
    extra_pos, extra_neg = contrast_traces(
        f, pos[:n_positive] + kept, neg[:n_negative] + left,
        lambda g: next((t for t in pool_pos if not holds(g, t)), None),
        lambda g: next((t for t in pool_neg if holds(g, t)), None))
    return Traces(tuple(pos[:n_positive] + kept + extra_pos),
                  tuple(neg[:n_negative] + left + extra_neg))


def faded_lassos(lasso: Lasso, props: Sequence[str]) -> list[Lasso]:
    """For each landmark of the lasso's cycle: the flight that goes round the cycle once per
    landmark and then keeps going round without it (visited, then never again), and the one
    that never visits it. Random lassos seldom leave a landmark for good after passing it, and
    only that tells "keep visiting A, B and C" from visiting them once in any order or in
    sequence (all the rounds first, so every order of them is met), or "every time at A, B
    later" from that and "go to A"."""
    out = []
    for p in props:
        if not any(p in state for state in lasso.cycle):
            continue
        without = tuple(state - {p} for state in lasso.cycle)
        rounds = lasso.cycle * len(props)
        out += [Lasso(lasso.prefix + rounds, without),
                Lasso(tuple(state - {p} for state in lasso.prefix), without)]
    return out


def rivals(f: Formula, max_tokens: int = 64, order: Sequence[str] = ()) -> list[Formula]:
    """The hypotheses the training search proposes over f's landmarks (`proposals`, in the
    task's order, then the others in the order f's postfix names them, and reversed, so that a
    reading with the order turned round is one), other than f itself. Without the task's order
    an ordered visit of three names them b, a, c (`!b U a` is written "b ! a U"), and its
    neighbours over a, b, c (the sequence, the strict order) were no rivals."""
    props = ltl.propositions(f)
    named = list(dict.fromkeys([*(p for p in order if p in props),
                                *(t for t in ltl.to_postfix(f).split() if t in props)]))
    postfixes = set(proposals(named, max_tokens)) | set(proposals(named[::-1], max_tokens))
    own = ltl.simplify(f)
    return [g for g in map(ltl.parse_postfix, sorted(postfixes)) if ltl.simplify(g) != own]


def contrast_traces(f: Formula, positive: Sequence["Trace | Lasso"],
                    negative: Sequence["Trace | Lasso"],
                    find_positive: Callable[[Formula], "Trace | Lasso | None"],
                    find_negative: Callable[[Formula], "Trace | Lasso | None"],
                    order: Sequence[str] = ()) -> tuple[list["Trace | Lasso"],
                                                        list["Trace | Lasso"]]:
    """For each rival hypothesis the given trajectories cannot tell from f (it holds on every
    positive and on no negative), one that does: find_positive(g), a trajectory of f that g
    breaks, else find_negative(g), one of g that breaks f. Without them the reward cannot
    tell an ordered visit from a sequenced one, or "at most 3 times" from "at most twice".
    order: the task's landmarks in the order it names them (`rivals`)."""
    extra_pos: list["Trace | Lasso"] = []
    extra_neg: list["Trace | Lasso"] = []
    for g in rivals(f, order=order):
        pos, neg = [*positive, *extra_pos], [*negative, *extra_neg]
        if not all(holds(g, t) for t in pos) or any(holds(g, t) for t in neg):
            continue
        t = find_positive(g)
        if t is not None:
            extra_pos.append(t)
            continue
        t = find_negative(g)
        if t is not None:
            extra_neg.append(t)
    return extra_pos, extra_neg


def traces(rng: random.Random, f: Formula, n_positive: int = 8, n_negative: int = 16,
           p_pair: float = 0.15, order: Sequence[str] = ()) -> Traces | None:
    """Positive and negative trajectories of f over its propositions and one unnamed
    landmark: lassos for a recurrence (`lasso_traces`), else finite traces, with contrast
    traces against every rival hypothesis they could not tell from f (`contrast_traces`), and
    the count and order contrasts (`visit_counts`, `order_contrasts` over ``order``, the
    task's landmarks in the order it names them), each labelled by f.
    Some letters of a finite trace hold two propositions at once (with probability p_pair per
    trace), so rewards follow LTLf semantics and not only one-landmark-at-a-time flights.
    None when no satisfying trajectory is found."""
    if ltl.semantics(f) == ltl.INFINITE:
        return lasso_traces(rng, f, n_positive, n_negative)
    props = sorted(ltl.propositions(f))
    positive = _sample(rng, f, props, n_positive, p_pair) or _sample(rng, f, props, n_positive,
                                                                      1.0)
    if not positive:
        return None
    negative = _sample(rng, ltl.neg(f), props, n_negative // 2, p_pair)
    letters = _letters(props, False)
    for t in sorted(positive, key=_canonical):
        for m in _mutations(rng, t, letters, 6):
            if m and not ltl.accepts(f, m):
                negative.add(tuple(m))
    pos, neg = sorted(positive, key=_canonical), sorted(negative, key=_canonical)
    rng.shuffle(pos)
    rng.shuffle(neg)
    pos, neg = pos[:n_positive], neg[:n_negative]
    letters = _letters(props, False)

    def find(h: Formula) -> Trace | None:
        t = satisfying_trace(rng, h, letters)
        return tuple(t) if t is not None else None

    # the task's own landmarks: a count's one (also with an avoided place), a list's order
    named = [p for p in order if p in props] or (props if len(props) == 1 else [])
    made = visit_counts(named[0]) if len(named) == 1 else order_contrasts(named)
    pos += [t for t in made if ltl.accepts(f, t) and t not in pos]
    neg += [t for t in made if not ltl.accepts(f, t) and t not in neg]
    extra_pos, extra_neg = contrast_traces(f, pos, neg,
                                           lambda g: find(ltl.conj(f, ltl.neg(g))),
                                           lambda g: find(ltl.conj(g, ltl.neg(f))), order)
    return Traces(tuple(pos + extra_pos), tuple(neg + extra_neg))


def order_contrasts(order: Sequence[str]) -> list[Trace]:
    """Flights through the landmarks in this order, away between stops, the same flight
    stopped one landmark short, and the flight stepping out of the order at each pair a, b:
    b visited early once and twice (b, a, b; b, b, a, b), and a left and re-entered once and
    twice before b (a, a, b; a, a, a, b). A list task is labelled on each: they tell an
    ordered visit from a sequence (which allows b before a), a strict order from an ordered
    visit (which allows going back to a), and an ordered visit from its untils without the
    last visit, the readings random traces seldom show apart. Each misreading is shown on two
    flights, not one: a reading that accepts one breaking flight keeps BREAKING_ACCEPTED (0.2)
    of the reward, so with one contrast the ordered reading of a strict order kept a sixth of
    an instruction's training weight (run e1's memory, session 13)."""
    if len(order) < 2:
        return []
    away = frozenset((OTHER,))

    def flight(stops: Sequence[str]) -> Trace:
        return (away, *(state for p in stops for state in (frozenset((p,)), away)))
    out = [flight(order), flight(order[:-1])]
    for i, (a, b) in enumerate(zip(order, order[1:])):
        head, tail = list(order[:i]), list(order[i + 2:])
        out += [flight([*head, *stops, *tail])
                for stops in ([b, a, b], [b, b, a, b], [a, a, b], [a, a, a, b])]
    return list(dict.fromkeys(out))


def visit_counts(p: str) -> list[Trace]:
    """Flights that visit p 0 to MAX_COUNT + 1 separate times, starting there or elsewhere and
    ending there or elsewhere. A one-landmark task (a count) is labelled on each: they tell
    "at most / at least / exactly n times" from their neighbours n - 1 and n + 1, and from a
    reading that is off by one only when the flight starts at p (`G !(!a & F (a & ...))`, which
    lets a flight starting at a come back once more than "at most" allows)."""
    at, away = frozenset((p,)), frozenset((OTHER,))
    out: list[Trace] = [(away,)]
    for k in range(1, MAX_COUNT + 2):
        for starts_there in (False, True):
            visits = [at, away] * k
            for ends_there in (False, True):
                t = ([] if starts_there else [away]) + (visits[:-1] if ends_there else visits)
                out.append(tuple(t))
    return out


def constrained_traces(rng: random.Random, task: Formula, constraint: Formula,
                       n_breaking: int = 3, order: Sequence[str] = ()) -> Traces | None:
    """Trajectories of task & constraint (`traces`, ``order`` the task's landmarks in order),
    the breaking ones joined by trajectories that do the task but break the constraint (fly
    over the avoided place): only those tell a reading that drops the constraint from one that
    keeps it. None when the conjunction has no satisfying trajectory."""
    f = ltl.conj(task, constraint)
    found = traces(rng, f, order=order)
    if found is None:
        return None
    breaking = traces(rng, ltl.conj(task, ltl.neg(constraint)), n_positive=n_breaking,
                      n_negative=0)
    extra = tuple(t for t in breaking.positive if not holds(f, t)) if breaking else ()
    return Traces(found.positive, found.negative + extra)
