"""The read-back (`patterns.readback`): every mission pattern family and the compositions the
grammar writes are said as a person would, and truthfully: whenever a family's words are used,
the formula means what that family's builder writes, on finite flights and on lassos, checked by
semantics that share no code with the recognition (`holds_finite` below, the lasso reference).
Anything else is still read, operator by operator."""
from __future__ import annotations

import itertools
import random
from typing import Sequence

import pytest

from ltl_lasso_reference import holds_on_lasso
from ltl_parser_node import patterns as P
from ltl_planner_node import ltl

A, K, PO, R = "at_ateneum", "at_kinopalatsi", "at_porthania", "at_helsinki_central_railway_station"
NAMES = {A: "Ateneum", K: "Kinopalatsi", PO: "Porthania", R: "Helsinki Central Railway Station"}
p = ltl.parse_postfix


@pytest.mark.parametrize("formula, said", [
    (P.visit([A]), "go to Ateneum"),
    (P.visit([A, PO]), "visit Ateneum and Porthania, in any order"),
    (P.sequenced_visit([A, PO, K]), "go to Ateneum, then Porthania, then Kinopalatsi"),
    (P.ordered_visit([A, PO]), "go to Porthania, but not before Ateneum"),
    (P.ordered_visit([A, PO, K]),
     "go to Kinopalatsi, but not before Porthania, nor to Porthania before Ateneum"),
    (P.strictly_ordered_visit([A, PO]), "go to Ateneum, then Porthania, without going to "
                                        "Porthania first or back to Ateneum in between"),
    (P.strictly_ordered_visit([A, PO, K]),
     "go to Ateneum, then Porthania, then Kinopalatsi, without going to any of them before the "
     "one before it, or back to one before reaching the next"),
    (P.patrolling([A, K]), "patrol Ateneum and Kinopalatsi"),
    (P.global_avoidance([R]), "never fly over Helsinki Central Railway Station"),
    (P.global_avoidance([A, K]), "never fly over Ateneum or Kinopalatsi"),
    (P.choice([A, PO]), "go to Ateneum or Porthania"),
    (P.end_at(K), "end at Kinopalatsi"),
    (P.stay(A), "stay at Ateneum the whole time"),
    (P.at_least(A, 3), "visit Ateneum at least 3 times"),
    (P.at_most(A, 2), "visit Ateneum at most twice"),
    (P.exactly(A, 1), "visit Ateneum exactly once"),
    (P.exactly(A, 2), "visit Ateneum exactly twice"),
    (P.past_avoidance(A, PO), "keep out of Ateneum until you have been to Porthania"),
    (P.future_avoidance(PO, A), "once you have been to Porthania, never go to Ateneum"),
    (P.delayed_reaction(PO, A), "every time you are at Porthania, go to Ateneum afterwards"),
    (P.prompt_reaction(PO, K), "every time you are at Porthania, go straight to Kinopalatsi next"),
    (P.bound_delay(PO, K), "every time you are at Porthania, go straight to Kinopalatsi next, "
                           "and come to Kinopalatsi only straight from Porthania"),
    (P.wait(A, PO), "stay at Ateneum until you go to Porthania"),
    (P.landing_route([A, PO, K]), "go to Ateneum, then Porthania, then end at Kinopalatsi"),
])
def test_every_family_reads_as_a_person_says_it(formula, said) -> None:
    assert P.readback(formula, NAMES) == said
    # ... with its and/or operands written the other way round, as the parser may write them
    # (a list in any order is said in the order written)
    assert P.recognise(mirrored(formula))[0] == P.recognise(formula)[0]
    assert words(P.readback(mirrored(formula), NAMES)) == words(said)


def words(text: str) -> list[str]:
    return sorted(text.replace(",", "").split())


def mirrored(f: ltl.Formula) -> ltl.Formula:
    if isinstance(f, str) or len(f) == 1:
        return f
    args = [mirrored(g) for g in f[1:]]
    return (f[0], *(args[::-1] if f[0] in "&|" else args))


@pytest.mark.parametrize("postfix, said", [
    # the issue's read-backs, spelled as models/helsinki writes them
    ("at_ateneum ! G at_porthania ! | G", "once you have been to Porthania, never go to Ateneum"),
    ("at_porthania ! at_ateneum F | G",
     "every time you are at Porthania, go to Ateneum afterwards"),
    ("at_kinopalatsi X at_porthania ! | G",
     "every time you are at Porthania, go straight to Kinopalatsi next"),
    ("at_ateneum ! at_porthania U at_ateneum F & at_porthania ! at_porthania at_porthania ! "
     "at_ateneum U U U &", "go to Porthania, then Ateneum, without going to Ateneum first or "
                           "back to Porthania in between"),
    ("at_ateneum ! at_porthania U", "keep out of Ateneum until you have been to Porthania"),
])
def test_the_issues_instructions_read_naturally(postfix, said) -> None:
    assert P.readback(p(postfix), NAMES) == said


@pytest.mark.parametrize("formula, said", [
    (ltl.conj(P.sequenced_visit([PO, A]), P.global_avoidance([R])),
     "go to Porthania, then Ateneum, and never fly over Helsinki Central Railway Station"),
    (("&", A, P.visit([PO])), "from Ateneum, go to Porthania"),
    (("&", ("&", A, P.visit([PO, K])), P.global_avoidance([R])),
     "from Ateneum, visit Porthania and Kinopalatsi, in any order, and never fly over Helsinki "
     "Central Railway Station"),
    (("&", A, P.landing_route([PO, K])), "from Ateneum, go to Porthania, then end at Kinopalatsi"),
    (("&", P.sequenced_visit([A, PO]), P.past_avoidance(R, A)),
     "go to Ateneum, then Porthania, and keep out of Helsinki Central Railway Station until you "
     "have been to Ateneum"),
    (("&", P.ordered_visit([A, PO]), P.global_avoidance([R, K])),
     "go to Porthania, but not before Ateneum, and never fly over Helsinki Central Railway "
     "Station or Kinopalatsi"),
    (("&", P.end_at(K), P.global_avoidance([A])), "end at Kinopalatsi, and never fly over Ateneum"),
    (("&", A, P.global_avoidance([K])), "from Ateneum, never fly over Kinopalatsi"),
    (A, "start at Ateneum"),
])
def test_compositions_read_as_one_sentence(formula, said) -> None:
    assert P.readback(formula, NAMES) == said


def test_a_list_of_one_landmark_reads_as_one_place() -> None:
    said = {family.name: family.say(["Kinopalatsi"]) for family in P.READ_BACK
            if family.takes == "list"}
    assert set(said.values()) == {"go to Kinopalatsi", "patrol Kinopalatsi",
                                  "never fly over Kinopalatsi", "end at Kinopalatsi"}, said


def test_a_patrol_with_an_avoidance_says_both() -> None:
    f = ("&", P.patrolling([A, K]), P.global_avoidance([PO]))
    assert P.readback(f, NAMES) == "patrol Ateneum and Kinopalatsi, and never fly over Porthania"


def test_what_no_family_writes_is_read_operator_by_operator() -> None:
    # G (a -> F b) with a third place: no family; the literal reading, its trigger said first
    f = p("at_porthania ! at_ateneum at_kinopalatsi | F | G")
    assert P.recognise(f) is None
    assert P.readback(f, NAMES) == ltl.describe(f, NAMES) == (
        "whenever at Porthania, eventually (at Ateneum or at Kinopalatsi)")
    # a patrol is not read as "end at", though simplify writes G F a as F G a
    assert P.readback(p("at_ateneum F G"), NAMES) == "patrol Ateneum"
    # the parts of a conjunction no family writes are each read
    assert P.readback(("&", P.visit([A]), P.stay(K)), NAMES) == (
        "go to Ateneum and stay at Kinopalatsi the whole time")


# ----------------------------------------------------------------------------- truthfulness

def holds_finite(f: ltl.Formula, trace: Sequence[frozenset[str]], i: int = 0) -> bool:
    """Textbook LTLf semantics (X strong, G through the last state), recursive on positions."""
    if isinstance(f, str):
        return f in trace[i]
    if len(f) == 1:
        return f == ltl.TRUE
    op, n, at = f[0], len(trace), lambda g, j: holds_finite(g, trace, j)
    later = range(i, n)
    if op == "!":
        return not at(f[1], i)
    if op in "&|":
        return (all if op == "&" else any)(at(g, i) for g in f[1:])
    if op == "->":
        return not at(f[1], i) or at(f[2], i)
    if op == "<->":
        return at(f[1], i) == at(f[2], i)
    if op == "X":
        return i + 1 < n and at(f[1], i + 1)
    if op == "F":
        return any(at(f[1], j) for j in later)
    if op == "G":
        return all(at(f[1], j) for j in later)
    until = any(at(f[2], j) and all(at(f[1], k) for k in range(i, j)) for j in later)
    if op == "U":
        return until
    if op == "W":
        return until or all(at(f[1], j) for j in later)
    released = all(at(f[2], j) or any(at(f[1], k) for k in range(i, j)) for j in later)
    if op == "R":
        return released
    return released and any(at(f[1], j) and at(f[2], j) for j in later)  # M


def same_meaning(f: ltl.Formula, g: ltl.Formula, rng: random.Random) -> bool:
    """f and g agree on random finite traces and random lassos over their landmarks (one
    landmark a step, as on a map, and sometimes two)."""
    props = sorted(ltl.propositions(f) | ltl.propositions(g))
    letters = [frozenset()] + [frozenset((q,)) for q in props] + [frozenset(props)]
    def run(n: int) -> list[frozenset[str]]:
        return [rng.choice(letters) for _ in range(n)]
    for _ in range(150):
        trace = run(rng.randint(1, 9))
        if holds_finite(f, trace) != holds_finite(g, trace):
            return False
        prefix, cycle = run(rng.randint(0, 3)), run(rng.randint(1, 4))
        if holds_on_lasso(f, prefix, cycle) != holds_on_lasso(g, prefix, cycle):
            return False
    return True


def assert_truthful(f: ltl.Formula, rng: random.Random) -> bool:
    """The read-back exists; when a family's words are used, f means that family's formula.
    True when a family was recognised."""
    assert P.readback(f, NAMES)
    found = P.recognise(f)
    if found is not None:
        family, args = found
        assert same_meaning(f, family.build(*args), rng), (ltl.to_infix(f), family.name, args)
    return found is not None


def test_every_proposal_reads_back_and_a_familys_words_mean_its_formula() -> None:
    # a proposal that avoids a landmark besides its task (`task & G !x`) is read as the task's
    # family and ", and never fly over X": its task is what must be recognised
    rng = random.Random(13)
    recognised = total = 0
    for k in (1, 2, 3):
        for named in itertools.permutations([A, PO, K], k):
            for postfix in P.proposals(list(named), max_tokens=64):
                f = p(postfix)
                total += 1
                avoiding = f[0] == "&" and f[2] in (P.global_avoidance([x]) for x in named)
                recognised += assert_truthful(f, rng) or avoiding and assert_truthful(f[1], rng)
    assert recognised > total * 0.8, (recognised, total)


def test_every_family_instance_is_recognised_as_what_it_means() -> None:
    rng = random.Random(3)
    for family in P.READ_BACK:
        for names in ([A], [A, PO], [A, PO, K]):
            for formula in (family.instances(names) if family in P.FAMILIES.values()
                            else [family.build(names)]):
                assert assert_truthful(formula, rng), (family.name, ltl.to_infix(formula))


def random_formula(rng: random.Random, depth: int) -> ltl.Formula:
    if depth == 0 or rng.random() < 0.3:
        return rng.choice([A, PO, K, A, PO, ltl.TRUE])
    op = rng.choice(ltl.OPERATORS)
    if op in ltl.UNARY:
        return (op, random_formula(rng, depth - 1))
    return (op, random_formula(rng, depth - 1), random_formula(rng, depth - 1))


def test_arbitrary_formulas_read_back_and_are_never_misread_as_a_family() -> None:
    rng = random.Random(29)
    for _ in range(1500):
        assert_truthful(random_formula(rng, 4), rng)
