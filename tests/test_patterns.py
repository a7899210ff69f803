"""The mission pattern library, its traces, the pattern annotator and LTLf equivalence: each
family means what its name says on hand-written traces, sampled traces are labelled right,
proposals cover the families, and MONA decides equivalence where traces cannot."""
from __future__ import annotations

import itertools
import os
import random
import re
import shutil
import subprocess
import sys

import pytest

from ltl_parser_node import annotate as ann
from ltl_parser_node import grammar
from ltl_parser_node import patterns as P
from ltl_parser_node.interfaces import mentioned_landmarks
from ltl_parser_node.semantics import MONA_AVAILABLE, distinguishing_trace, equivalent, \
    mona_equivalent, mona_output, progression_equivalent
from ltl_parser_node.text import LandmarkMatcher
from ltl_planner_node import ltl

A, B, C = "at_a", "at_b", "at_c"


def trace(*states: str) -> list[set[str]]:
    """'a' -> {at_a}; '-' -> nothing named; 'ab' -> {at_a, at_b}."""
    return [set() if s == "-" else {f"at_{ch}" for ch in s} for s in states]


@pytest.mark.parametrize("formula, accepted, rejected", [
    (P.visit([A, B]), [("b", "a")], [("a", "-")]),
    (P.sequenced_visit([A, B]), [("b", "a", "b")], [("b", "a")]),
    (P.ordered_visit([A, B]), [("a", "b")], [("b", "a", "b"), ("a", "-")]),
    (P.strictly_ordered_visit([A, B]), [("a", "-", "b")], [("a", "-", "a", "b")]),
    (P.global_avoidance([A, B]), [("c", "-")], [("c", "b")]),
    (P.choice([A, B]), [("b",)], [("c",)]),
    (P.end_at(A), [("b", "a")], [("a", "b")]),
    (P.stay(A), [("a", "a")], [("a", "b")]),
    (P.at_least(A, 2), [("a", "-", "a")], [("a", "a", "-")]),
    (P.at_most(A, 1), [("a", "a", "-")], [("a", "-", "a")]),
    (P.exactly(A, 2), [("a", "-", "a"), ("a", "-", "a", "-")], [("a",), ("a", "-", "a", "-", "a")]),
    (P.past_avoidance(A, B), [("b", "a")], [("a", "b"), ("c",)]),
    (P.future_avoidance(A, B), [("b", "a", "c"), ("b", "a")],
     [("a", "b"), ("ab",), ("a", "-", "b")]),
    (P.delayed_reaction(A, B), [("a", "c", "b"), ("c",)], [("b", "a")]),
    (P.prompt_reaction(A, B), [("a", "b")], [("a", "c", "b")]),
    (P.bound_delay(A, B), [("a", "b", "-")], [("c", "b"), ("a", "c")]),
    (P.wait(A, B), [("a", "a", "b")], [("a", "c", "b")]),
])
def test_each_family_means_what_it_says(formula, accepted, rejected) -> None:
    for states in accepted:
        assert ltl.accepts(formula, trace(*states)), (ltl.to_infix(formula), states)
    for states in rejected:
        assert not ltl.accepts(formula, trace(*states)), (ltl.to_infix(formula), states)


@pytest.mark.parametrize("name", sorted(P.FAMILIES))
def test_sampled_traces_are_labelled_by_the_formula(name) -> None:
    rng = random.Random(1)
    family = P.FAMILIES[name]
    for formula in family.instances([A, B, C])[:3]:
        found = P.traces(rng, formula)
        assert found is not None and found.positive and found.negative, name
        assert all(P.holds(formula, t) for t in found.positive)
        assert not any(P.holds(formula, t) for t in found.negative)


@pytest.mark.parametrize("formula", [
    P.ordered_visit([A, B, C]), P.strictly_ordered_visit([A, B]), P.sequenced_visit([B, A]),
    P.at_most(A, 3), P.at_most(A, 1), P.at_least(A, 2), P.exactly(A, 2),
    P.bound_delay(A, B), P.prompt_reaction(A, B), P.past_avoidance(A, B),
    P.delayed_reaction(A, B), P.patrolling([A, B]),
], ids=ltl.to_infix)
def test_traces_tell_the_formula_from_every_rival_the_search_proposes(formula) -> None:
    # e.g. an ordered visit from the sequenced one (b, a, b must be a negative), "at most 3
    # times" from "at most twice" (a positive visiting 3 times), the order reversed
    found = P.traces(random.Random(3), formula)
    assert found is not None
    for rival in P.rivals(formula):
        told_apart = (not all(P.holds(rival, t) for t in found.positive)
                      or any(P.holds(rival, t) for t in found.negative))
        assert told_apart or equivalent(formula, rival), ltl.to_infix(rival)


D = "at_d"


@pytest.mark.parametrize("formula, misreading", [
    (P.strictly_ordered_visit([A, B, C]), P.ordered_visit([A, B, C])),
    (P.strictly_ordered_visit([A, B, C, D]), P.ordered_visit([A, B, C, D])),
    (P.ordered_visit([A, B, C]), P.sequenced_visit([A, B, C])),
    (P.ordered_visit([A, B, C, D]), P.strictly_ordered_visit([A, B, C, D])),
], ids=lambda f: ltl.to_infix(f)[:40])
def test_order_traces_break_what_a_misreading_of_the_order_ignores(formula, misreading) -> None:
    # a strict order read without its no-return part, an ordered visit read as a sequence or
    # as a strict order: for three or more landmarks random traces seldom told them apart
    # (the rivals listed them b, a, c), so every seed must, given the task's order
    order = [A, B, C, D][:len(ltl.propositions(formula))]
    for seed in range(5):
        found = P.traces(random.Random(seed), formula, order=order)
        assert not all(P.holds(misreading, t) for t in found.positive) \
            or any(P.holds(misreading, t) for t in found.negative), seed
    assert misreading in P.rivals(formula, order=order)


def test_order_contrasts_step_out_of_the_order_once_and_twice_at_each_pair() -> None:
    # the stops of each flight (away between every two): in order, one short, b early once
    # and twice, a re-entered once and twice
    away = frozenset((P.OTHER,))
    made = P.order_contrasts([A, B, C])
    assert all(t[0] == away and t[-1] == away and all(s == away for s in t[::2]) for t in made)
    flights = [tuple(next(iter(s)) for s in t if s != away) for t in made]
    assert sorted(flights) == sorted({
        (A, B, C), (A, B), (B, A, B, C), (B, B, A, B, C), (A, A, B, C), (A, A, A, B, C),
        (A, C, B, C), (A, C, C, B, C), (A, B, B, C), (A, B, B, B, C)})
    assert P.order_contrasts([A]) == []


@pytest.mark.parametrize("intent, misreading", [
    (P.strictly_ordered_visit([A, B]), P.ordered_visit([A, B])),
    (P.strictly_ordered_visit([A, B, C]), P.ordered_visit([A, B, C])),
    (P.ordered_visit([A, B]), P.sequenced_visit([A, B])),
    (P.ordered_visit([A, B, C]), P.sequenced_visit([A, B, C])),
    (P.ordered_visit([A, B]), ("F", P.ordered_visit([A, B]))),
    (P.ordered_visit([A, B, C]), ltl.conj(("U", ("!", B), A), ("U", ("!", C), B))),
])
def test_an_order_misreading_accepts_at_least_two_breaking_flights(intent, misreading) -> None:
    # a misreading that accepts one breaking trajectory keeps a fifth of the reward
    # (train_general.BREAKING_ACCEPTED), enough to be learned beside the intent; on two, 1/25
    order = [A, B, C][:len(ltl.propositions(intent))]
    for seed in range(3):
        found = P.traces(random.Random(seed), intent, order=order)
        assert all(P.holds(misreading, t) for t in found.positive), seed
        assert sum(P.holds(misreading, t) for t in found.negative) >= 2, seed


def test_a_patrol_is_told_by_lassos_from_ending_at_both() -> None:
    patrol = P.patrolling([A, B])
    found = P.traces(random.Random(2), patrol)
    assert found is not None and all(isinstance(t, P.Lasso) for t in found.positive)
    end_at_both = ltl.conj(P.end_at(A), P.end_at(B))  # the same as the patrol under LTLf
    assert any(not P.holds(end_at_both, t) for t in found.positive)
    assert P.holds(patrol, P.Lasso((), (frozenset({A}), frozenset(), frozenset({B}))))


def test_a_patrol_does_not_fit_a_finite_visit() -> None:
    visit = (frozenset({B}), frozenset({A}))
    assert P.holds(P.visit([A]), visit)
    assert not P.holds(P.patrolling([A]), visit)  # under LTLf: "end at a", which it does
    assert P.holds(P.patrolling([A]), P.Lasso(visit, (frozenset({A}), frozenset({B}))))


def test_proposals_hold_every_family_over_the_named_landmarks() -> None:
    proposed = set(P.proposals([A, B], max_tokens=64))
    for family in P.FAMILIES.values():
        for formula in family.instances([A, B]):
            if len(ltl.to_postfix(formula).split()) <= 64:
                assert ltl.to_postfix(formula) in proposed, family.name


@pytest.mark.parametrize("family", sorted(set(P.FAMILIES) - {"global_avoidance"}))
def test_every_family_with_an_avoid_clause_is_offered_to_the_search(family) -> None:
    # "whenever you are at A, go to B next, but avoid C" (C said last) and "avoid C. every
    # time ..." (C said first): offered only visits, sequences and orders with an avoidance,
    # the search had no rewarded reading for half of every reaction's instructions
    for named, avoided in (([A, B, C], [C]), ([C, A, B], [C]), ([A, B, C, D], [C, D]),
                           ([C, D, A, B], [C, D])):
        proposed = set(P.proposals(named, max_tokens=64))
        for task in P.FAMILIES[family].instances([A, B]) + [P.landing_route([A, B])]:
            wanted = ltl.to_postfix(("&", task, P.global_avoidance(avoided)))
            assert wanted in proposed, (ltl.to_infix(task), avoided)


@pytest.mark.parametrize("family", ["ordered_visit", "strictly_ordered_visit"])
def test_an_order_said_back_to_front_is_offered_to_the_search(family) -> None:
    # "go to Beta, but not before Alpha" names Beta first: unless the search is offered the
    # order Alpha, Beta, the best-rewarded reading it has is a wrong one (the sequence, !b U a)
    from ltl_parser_node.train_general import pattern_reward
    formula = P.FAMILIES[family].build([A, B])
    found = P.traces(random.Random(0), formula, order=[A, B])
    example = ann.PatternExample("go to beta, but not before alpha", "map", family,
                                 ltl.to_postfix(formula), found.positive, found.negative)
    named_first_to_last = [B, A]
    rewards = [pattern_reward(example, p, {A, B})
               for p in P.proposals(named_first_to_last, max_tokens=64)]
    assert max(rewards) == 1.0


@pytest.fixture(scope="module")
def pattern_examples():
    maps = [ann.random_map(random.Random(i), i) for i in range(3)]
    return maps, ann.PatternAnnotator(maps, seed=4).examples(120)


def test_pattern_instructions_name_their_landmarks_and_fit_their_traces(pattern_examples) -> None:
    maps, examples = pattern_examples
    matchers = {m.name: LandmarkMatcher(m.table()) for m in maps}
    families = {e.family for e in examples}
    assert len(families) >= 12, families
    for e in examples:
        formula = ltl.parse_postfix(e.formula)
        assert set(mentioned_landmarks(e.utterance, matchers[e.map_name])) == \
            set(ltl.propositions(formula)), (e.utterance, e.formula)
        assert all(P.holds(formula, t) for t in e.positive)
        assert not any(P.holds(formula, t) for t in e.negative)


def test_pattern_files_round_trip(pattern_examples, tmp_path) -> None:
    maps, examples = pattern_examples
    ann.write_patterns(maps, examples, tmp_path)
    read_maps, read_examples = ann.read_patterns(tmp_path)
    assert read_examples == examples
    assert {m.name: m.variants for m in read_maps.values()} == {m.name: m.variants for m in maps}


@pytest.fixture(scope="module")
def two_folders(tmp_path_factory):
    """Two patterns folders as `--patterns` writes them, each seed with its own random-0, -1."""
    root = tmp_path_factory.mktemp("mix")
    for name, seed in (("old", "1"), ("new", "2")):
        ann.main(["--patterns", "12", "--seed", seed, "--random-maps", "2",
                  "--out", str(root / name)])
    return root / "old", root / "new"


def test_a_mix_keeps_each_example_on_its_own_renamed_map_in_a_seeded_order(
        two_folders, tmp_path) -> None:
    old, new = two_folders
    (old_maps, old_examples), (new_maps, new_examples) = map(ann.read_patterns, two_folders)
    assert old_maps["random-0"] != new_maps["random-0"]  # why the mix renames them
    for out in (tmp_path / "one", tmp_path / "two"):
        assert ann.main(["--mix", f"{old}:8", f"{new}:5", "--out", str(out)]) == 0
    for name in (ann.MAPS_FILE, ann.PATTERNS_FILE):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
    maps, mixed = ann.read_patterns(tmp_path / "one")
    shared = set(ann.SHARED_MAPS) & set(old_maps)
    assert "helsinki" in shared
    assert set(maps) == shared | {f"{tag}-random-{i}" for tag in ("old", "new") for i in (0, 1)}
    for name in shared:
        assert maps[name].variants == old_maps[name].variants == new_maps[name].variants
    for tag, source in (("old", old_maps), ("new", new_maps)):
        assert maps[f"{tag}-random-1"].variants == source["random-1"].variants
    expected = [ex.to_json() | {"map": ex.map_name if ex.map_name in shared
                                else f"{tag}-{ex.map_name}"}
                for tag, examples, n in (("old", old_examples, 8), ("new", new_examples, 5))
                for ex in examples[:n]]
    assert [ex.to_json() for ex in mixed] != expected  # shuffled, so the dev part holds both
    random.Random(0).shuffle(expected)
    assert [ex.to_json() for ex in mixed] == expected
    for ex in mixed:
        assert ltl.propositions(ltl.parse_postfix(ex.formula)) <= set(maps[ex.map_name].variants)
    ann.main(["--mix", f"{old}:8", f"{new}:5", "--seed", "1", "--out", str(tmp_path / "s1")])
    assert ann.read_patterns(tmp_path / "s1")[1] != mixed


@pytest.mark.parametrize("spec", ["folder", "folder:", ":3", "folder:0", "folder:-2",
                                  "folder:2.5", "folder:x"])
def test_a_mix_spec_is_a_folder_and_a_positive_count(spec, capsys) -> None:
    with pytest.raises(SystemExit):
        ann.main(["--mix", spec, "--out", "unused"])
    assert f"{spec!r}" in capsys.readouterr().err


def test_a_mix_refuses_what_it_cannot_take_whole(two_folders, tmp_path, capsys) -> None:
    old, new = two_folders
    twin = shutil.copytree(old, tmp_path / "elsewhere" / "old")
    maps, examples = ann.read_patterns(new)
    maps["helsinki"] = ann.LandmarkMap("helsinki", {"at_x": ("X", )})
    ann.write_patterns(list(maps.values()), examples, tmp_path / "renamed")
    for args, says in (([f"{old}:13"], "holds 12 examples, not 13"),
                       ([f"{old}:3", f"{tmp_path / 'renamed'}:3"], "helsinki's landmarks"),
                       ([f"{tmp_path / 'none'}:3"], "cannot read pattern examples"),
                       ([f"{old}:3", f"{twin}:3"], "two folders named 'old'"),
                       ([f"{old}:3", "--patterns", "4"], "give one")):
        with pytest.raises(SystemExit):
            ann.main(["--mix", *args, "--out", str(tmp_path / "out")])
        assert says in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


_WRITE_EXAMPLES = """
import random
from ltl_parser_node import annotate as ann
maps = [ann.random_map(random.Random(i), i) for i in range(3)]
for e in ann.PatternAnnotator(maps, seed=4).examples(60):
    print(e.utterance, e.formula, [sorted(map(sorted, t)) for t in e.positive + e.negative
                                   if not hasattr(t, "cycle")])
"""


def test_a_seeded_annotator_writes_the_same_examples_in_every_process() -> None:
    # a frozenset's order follows the string hash seed, which each process draws anew
    runs = [subprocess.run([sys.executable, "-c", _WRITE_EXAMPLES], capture_output=True,
                           text=True, timeout=300, env={**os.environ, "PYTHONHASHSEED": seed},
                           check=True).stdout for seed in ("1", "2")]
    assert runs[0] == runs[1]


def test_equivalence_sees_through_spellings_and_finds_differences() -> None:
    assert equivalent(P.ordered_visit([A, B]), ("U", ("!", B), ("&", A, ("F", B))))
    assert equivalent("at_a G F at_b G F &", "at_a F G at_b F G &")
    assert not equivalent(P.sequenced_visit([A, B]), P.ordered_visit([A, B]))
    assert distinguishing_trace(P.visit([A, B]), P.sequenced_visit([A, B])) is not None


@pytest.mark.skipif(not MONA_AVAILABLE, reason="the mona binary is not installed")
def test_mona_decides_equivalence() -> None:
    # "at most once" two ways: never a, leave and a again; once at a, a or never a afterwards
    once_left = ("G", ("|", ("!", A), ("G", ("|", A, ("G", ("!", A))))))
    assert mona_equivalent(P.at_most(A, 1), once_left)
    assert equivalent(P.at_most(A, 1), once_left)
    assert not mona_equivalent(P.visit([A, B]), P.sequenced_visit([A, B]))


_ASK_MONA = """
import sys
from ltl_parser_node.semantics import mona_output
unsat = sys.argv[1] == "unsat"
text = "p0 & !p0" if unsat else "F(p0) & F(p1)"
print(sum(("Formula is unsatisfiable" in mona_output(text)) != unsat for _ in range(40)))
"""


@pytest.mark.skipif(not MONA_AVAILABLE, reason="needs MONA (Debian package 'mona')")
def test_processes_asking_mona_at_once_each_get_their_own_answer() -> None:
    # ltlf2dfa's to_dfa writes every formula to one file in its package: two processes
    # sharing it read each other's automata (about a third of the answers wrong).
    askers = [subprocess.Popen([sys.executable, "-c", _ASK_MONA, kind], stdout=subprocess.PIPE,
                               text=True) for kind in ("unsat", "sat")]
    wrong = [int(p.communicate(timeout=300)[0]) for p in askers]
    assert wrong == [0, 0]


@pytest.mark.parametrize("family", sorted(ann.LANG2LTL_FAMILIES + ("choice", "end_at", "stay")))
def test_every_phrasing_names_each_landmark_once_filled(family) -> None:
    rng = random.Random(7)
    build = P.FAMILIES[family]
    sizes = (1,) if build.takes in ("one", "count") else (2,) if build.takes == "pair" \
        else range(ann._LIST_SIZES[family][0], ann._LIST_SIZES[family][1] + 1)
    for k in sizes:
        names = ["Alpha Hall", "Beta Park", "Gamma Pier", "Delta Dock", "Epsilon Inn"][:k]
        intent = grammar.PatternIntent(family, tuple(names), 2 if build.takes == "count" else 0)
        for _ in range(60):
            text = grammar.render(intent, names, rng)
            assert "{" not in text and all(n in text for n in names), (family, text)


def test_order_said_pair_by_pair_names_what_must_not_come_early() -> None:
    names = ["Alpha", "Beta", "Gamma"]
    said = {grammar.render(grammar.PatternIntent("ordered_visit", tuple(names)), names,
                           random.Random(i)) for i in range(400)}
    assert any("Beta before Alpha" in t and "Gamma before Beta" in t for t in said)


def test_avoidance_said_after_the_first_stop_keeps_the_route_in_order() -> None:
    text = ann._avoiding_on_the_first_leg(random.Random(0), ["Alpha", "Beta", "Gamma"], "Delta",
                                          land=True)
    assert text.index("Alpha") < text.index("Delta") < text.index("Beta") \
        < text.index("land at Gamma"), text


@pytest.mark.parametrize("clause", grammar.AVOID_BEFORE + grammar.AVOID_UNTIL_AFTER
                         + tuple(c for cs in grammar.AVOID_AFTER.values() for c in cs))
def test_every_avoid_clause_names_the_avoided_place_once(clause) -> None:
    text = clause.format(x="Delta Dock", a="Alpha Hall")
    assert "{" not in text and text.count("Delta Dock") == 1, clause


def _constraint(formula: ltl.Formula) -> tuple[ltl.Formula, ltl.Formula] | None:
    """(task, constraint) of an instruction whose constraint was attached by the annotator:
    task & G !x (& G !y), or task & (!x U a)."""
    if formula[0] != "&":
        return None
    task, c = formula[1], formula[2]
    avoids = c[1:] if c[0] == "&" else (c,)
    until = c[0] == "U" and c[1][0] == "!" and isinstance(c[1][1], str) and isinstance(c[2], str)
    if until or all(a[0] == "G" and a[1][0] == "!" and isinstance(a[1][1], str) for a in avoids):
        return task, c
    return None


@pytest.fixture(scope="module")
def constrained_examples():
    maps = [ann.random_map(random.Random(i), i) for i in range(3)]
    examples = ann.PatternAnnotator(maps, seed=11).examples(500)
    return [(e, *split) for e in examples if e.family in ann.CONSTRAINED_FAMILIES
            and (split := _constraint(ltl.parse_postfix(e.formula))) is not None]


def test_every_task_family_is_asked_with_an_avoid_clause(constrained_examples) -> None:
    families = {e.family for e, _, _ in constrained_examples}
    # global avoidance, the avoid family itself, is not given a second one
    assert families >= set(ann.CONSTRAINED_FAMILIES) - {"global_avoidance"}, families
    assert any(c[0] == "U" for _, _, c in constrained_examples)


def test_but_while_without_and_a_second_sentence_all_attach_avoidance(constrained_examples) -> None:
    said = [e.utterance.lower() for e, _, _ in constrained_examples]
    for connective in (" but ", " while ", " without ", ", and ", ". "):
        assert sum(connective in s for s in said) >= 5, connective


def test_but_is_said_with_avoidance_at_least_as_often_as_with_an_order() -> None:
    maps = [ann.random_map(random.Random(i), i) for i in range(3)]
    examples = ann.PatternAnnotator(maps, seed=12).examples(400)
    with_but = [e for e in examples if " but " in e.utterance.lower()]
    avoiding = [e for e in with_but if " G " in f" {e.formula} " and "! G" in e.formula
                or " U " in f" {e.formula} " and e.family in ann.AVOID_UNTIL_FAMILIES]
    assert 2 * len(avoiding) >= len(with_but), (len(avoiding), len(with_but))


def test_breaking_trajectories_do_the_task_and_cross_the_avoided_place(
        constrained_examples) -> None:
    for e, task, constraint in constrained_examples:
        avoided = {c[1][1] for c in (constraint[1:] if constraint[0] == "&" else (constraint,))}
        crossing = [t for t in e.negative if P.holds(task, t) and not P.holds(constraint, t)]
        assert crossing, e.utterance
        states = [s for t in crossing
                  for s in (t.prefix + t.cycle if isinstance(t, P.Lasso) else t)]
        assert any(s & avoided for s in states), e.utterance


def test_constrained_traces_for_go_to_x_but_never_over_y() -> None:
    # "go to Alpha but never fly over Beta": a flight that reaches Alpha over Beta must break it
    found = P.constrained_traces(random.Random(0), ("F", A), P.global_avoidance([B]))
    assert all(P.holds(("&", ("F", A), ("G", ("!", B))), t) for t in found.positive)
    assert any(P.holds(("F", A), t) and any(B in s for s in t) for t in found.negative)


@pytest.mark.skipif(not MONA_AVAILABLE, reason="needs MONA (Debian package 'mona')")
def test_mona_stopped_at_its_deadline_gives_no_verdict_and_no_equivalence() -> None:
    nested = "(p0 U (p1 U (p2 U (p3 U (p4 U (p5 U (p6 U (p7 U (p8 U (p9 U (p10 U p11)))))))))))"
    with pytest.raises(TimeoutError):
        mona_output(nested, timeout_s=1e-6)
    same = ("F", ("&", A, ("G", C))), ("F", ("&", ("G", C), A))
    assert mona_equivalent(*same)
    assert not mona_equivalent(*same, timeout_s=1e-6)
    # "go to A, never C" said twice over: no random trace tells these apart, the progressions
    # show them one meaning without MONA
    once = ("&", ("F", A), ("G", ("!", C)))
    twice = ("&", ("F", once), ("G", ("!", C)))
    assert distinguishing_trace(once, twice) is None
    assert equivalent(once, twice, timeout_s=0.0) and progression_equivalent(once, twice)


def _lang2ltl_style_at_least(a: str, n: int) -> ltl.Formula:
    """At least n visits spelled with untils, each visit held until left (written for the test
    from the catalogue's definition): F (a & (a U (!a & (!a U F (a & ...)))))."""
    out: ltl.Formula = ("F", a)
    for _ in range(n - 1):
        out = ("F", ("&", a, ("U", a, ("&", ("!", a), ("U", ("!", a), out)))))
    return out


def test_progression_decides_the_counting_chains_mona_cannot_build() -> None:
    for n in range(1, P.MAX_COUNT + 1):
        spelled = ("!", _lang2ltl_style_at_least(A, n + 1))
        assert progression_equivalent(P.at_most(A, n), spelled) is True, n
        assert equivalent(P.at_most(A, n), spelled), n
        assert progression_equivalent(P.at_most(A, n), ("!", _lang2ltl_style_at_least(A, n))) \
            is False, n
        assert progression_equivalent(P.exactly(A, n), P.at_least(A, n)) is False, n


def test_a_flight_has_a_first_state_so_a_patrol_equals_eventually_patrolling() -> None:
    patrol = P.patrolling([A, B])
    assert equivalent(patrol, ("F", patrol))
    assert not equivalent(patrol, P.visit([A, B]))
    if MONA_AVAILABLE:  # MONA also reads the empty word, on which only the patrol holds
        assert mona_equivalent(patrol, ("F", patrol))


@pytest.mark.skipif(not MONA_AVAILABLE, reason="needs MONA (Debian package 'mona')")
def test_progression_and_mona_agree_on_the_families() -> None:
    formulas = [P.visit([A, B]), P.sequenced_visit([A, B]), P.ordered_visit([A, B]),
                P.strictly_ordered_visit([A, B]), P.past_avoidance(B, A), P.wait(A, B),
                P.delayed_reaction(A, B), P.future_avoidance(A, B), P.bound_delay(A, B),
                P.at_most(A, 2), P.exactly(A, 1), ("F", ("&", A, ("F", ("&", B, ("G", A))))),
                ("!", _lang2ltl_style_at_least(A, 3)), ("U", ("!", B), ("&", A, ("F", B)))]
    for i, f in enumerate(formulas):
        for g in formulas[i:]:
            assert progression_equivalent(f, g) == mona_equivalent(f, g), (f, g)


def test_count_traces_tell_each_count_from_its_neighbours_and_the_off_by_one_start() -> None:
    # "at most twice" read as "never three visits after being away": a flight that starts at
    # A and comes back three times breaks the first and not the second
    off_by_one = ("G", ("!", ("&", ("!", A), P.at_least(A, 2))))
    for seed in range(3):
        found = P.traces(random.Random(seed), P.at_most(A, 1))
        assert any(P.holds(off_by_one, t) for t in found.negative), seed
        for n in range(1, P.MAX_COUNT + 1):
            for build in (P.at_most, P.at_least, P.exactly):
                found = P.traces(random.Random(seed), build(A, n))
                for rival in {build(A, n - 1) if n > 1 else None, build(A, n + 1)} - {None}:
                    told = not all(P.holds(rival, t) for t in found.positive) \
                        or any(P.holds(rival, t) for t in found.negative)
                    assert told, (build.__name__, n, seed)


def test_a_count_with_an_avoid_clause_still_breaks_the_count() -> None:
    # "at most twice, but avoid X": with two landmarks the count contrasts were left out, and
    # nothing told the task from "never X" (read `G (!x | a)`, the same on one-place states)
    x = "at_x"
    avoiding_only = ("G", ("|", ("!", x), A))
    for seed in range(4):
        for n in range(1, P.MAX_COUNT + 1):
            for build in (P.at_most, P.exactly):
                found = P.constrained_traces(random.Random(seed), build(A, n),
                                             P.global_avoidance([x]), order=[A])
                assert any(P.holds(avoiding_only, t) for t in found.negative), \
                    (build.__name__, n, seed)


def test_lassos_tell_a_patrol_from_one_visit_in_any_order_or_sequence() -> None:
    # random lassos seldom leave a landmark for good after passing it: a patrol of three
    # tied with "visit them once" and with sequences for about 2 in 5 instructions
    for seed in range(6):
        for ps in ([A, B, C], [A, B, C, D]):
            patrol = P.patrolling(ps)
            found = P.traces(random.Random(seed), patrol)
            for order in itertools.permutations(ps):
                for once in (P.sequenced_visit(list(order)), P.visit(list(order))):
                    assert any(P.holds(once, t) for t in found.negative), (seed, order)


def test_a_reaction_is_shown_holding_on_a_flight_that_never_meets_its_trigger() -> None:
    # "every time at A, B later" asks for no visit to A: on about 1 in 10 instructions every
    # positive lasso met A, and `G (a -> F b) & F a` earned the full reward too
    needs_a = ltl.conj(P.delayed_reaction(A, B), ("F", A))
    for seed in range(30):
        found = P.traces(random.Random(seed), P.delayed_reaction(A, B))
        assert not all(P.holds(needs_a, t) for t in found.positive), seed


def test_faded_lassos_leave_each_landmark_after_the_rounds_or_never_visit_it() -> None:
    lasso = P.Lasso((frozenset(),), (frozenset({A}), frozenset({B})))
    faded = P.faded_lassos(lasso, [A, B, C])
    assert len(faded) == 4  # C is not in the cycle
    left_a = faded[0]
    assert left_a.prefix == (frozenset(),) + lasso.cycle * 3
    assert left_a.cycle == (frozenset(), frozenset({B}))
    assert P.holds(P.visit([A, B]), left_a) and not P.holds(P.patrolling([A, B]), left_a)
    assert not P.holds(P.visit([A]), faded[1])


@pytest.mark.parametrize("family, k, count, said", [
    ("upper_restricted_avoidance", 1, 2, (" or fewer", "not more than", " or less")),
    ("lower_restricted_avoidance", 1, 3, ("at a minimum", " or more often", "not fewer than")),
    ("exact_restricted_avoidance", 1, 4, ("neither more nor fewer", " only four times",
                                          " only 4 times", "and then never again")),
    ("ordered_visit", 4, 0, ("ahead of its turn", "its predecessor", "only after the one")),
    ("ordered_visit", 2, 0, ("no sooner than after", "has to wait until")),
    ("strictly_ordered_visit", 5, 0, ("once you leave a place", "never revisiting a place")),
    ("strictly_ordered_visit", 2, 0, ("once you leave", "just one visit to")),
    ("ordered_visit", 2, 0, ("must come before", "not Beta Park until Alpha Hall", "only then",
                             "is off limits until")),
    ("ordered_visit", 3, 0, ("off limits until the one before it", "before its turn")),
    ("strictly_ordered_visit", 2, 0, ("never return to Alpha Hall before", "left for good")),
    ("strictly_ordered_visit", 4, 0, ("never returning to a place you have left",
                                      "no going back", "doubling back")),
    ("upper_restricted_avoidance", 1, 3, ("but no more than", "is not to be visited more than",
                                          "do not go there again")),
    ("exact_restricted_avoidance", 1, 2, ("not once more", "no more, no less",
                                          "not fewer and not more")),
    ("patrolling", 5, 0, ("over and over again", "endless rounds", "keep returning to")),
    # said back to front, choices and visits in any order: where served models misread
    ("ordered_visit", 2, 0, ("Beta Park, but only once Alpha Hall is done",
                             "Beta Park has to wait until you've been to Alpha Hall",
                             "Beta Park is to be visited only after Alpha Hall has been")),
    ("strictly_ordered_visit", 2, 0, ("before Beta Park, visit Alpha Hall a single time",)),
    ("sequenced_visit", 2, 0, ("before setting off for Beta Park, stop at Alpha Hall",
                               "once you have arrived at Alpha Hall, carry on to Beta Park")),
    ("choice", 2, 0, ("you can choose: Alpha Hall or Beta Park",
                      "either Alpha Hall or Beta Park is fine", "whichever of Alpha Hall and")),
    ("choice", 3, 0, ("you can choose: Alpha Hall, Beta Park",)),
    ("visit", 2, 0, ("stop at Alpha Hall and at Beta Park, in either order",
                     "you pick which one first")),
    ("visit", 3, 0, ("; any order is fine", "the order is up to you")),
    # lists of three named out of turn, with the right intent's words
    ("sequenced_visit", 3, 0, ("but start with Alpha Hall", " last, and before it Alpha Hall",
                               "stop at Beta Park between Alpha Hall and Gamma Pier")),
    ("ordered_visit", 3, 0, ("Gamma Pier only after Beta Park, and Beta Park only after Alpha Hall",
                             "Gamma Pier must not be visited before Beta Park, nor Beta Park "
                             "before Alpha Hall", "none of them before its turn")),
    ("strictly_ordered_visit", 3, 0, ("each only once before moving on to the next",
                                      ", but start with Alpha Hall; visit each only once")),
    ("delayed_reaction", 2, 0, ("whenever you pass Alpha Hall, head to Beta Park afterwards",)),
    ("prompt_reaction", 2, 0, ("whenever you pass Alpha Hall, head straight to Beta Park",)),
])
def test_the_grammar_says_counts_orders_and_patrols_in_these_words(family, k, count, said) -> None:
    # phrasings written for this test: each is said by some rendering of the family
    names = ["Alpha Hall", "Beta Park", "Gamma Pier", "Delta Dock", "Epsilon Inn"][:k]
    intent = grammar.PatternIntent(family, tuple(names), count)
    texts = {grammar.render(intent, names, random.Random(i)) for i in range(3000)}
    for words in said:
        assert any(words in t for t in texts), (family, words)


NAMES = ["Alpha Hall", "Beta Park", "Gamma Pier", "Delta Dock", "Epsilon Inn"]


@pytest.mark.parametrize("k", [3, 4, 5])
@pytest.mark.parametrize("family", P.ORDER_FAMILIES)
def test_a_list_of_three_or_more_is_said_in_other_orders_than_it_is_flown(family, k) -> None:
    # people name the goal first or a stop late ("visit C last, and before it A, then B";
    # "go to B, then C, but start with A"; "go to A then C, and stop at B between A and C").
    # Said front to back only (1.2 % of the 3+ orders of seed-63 data named otherwise), the
    # served model bound an unseen wording's landmarks in the order they were named
    names = NAMES[:k]
    intent = grammar.PatternIntent(family, tuple(names))
    named = [sorted(names, key=grammar.render(intent, names, random.Random(i)).find)
             for i in range(1500)]
    for shape in (names[::-1], names[1:] + names[:1], names[-1:] + names[:-1]):
        assert shape in named, (family, shape)
    put_in_between = [o for o in named if o[-1] in names[1:-1]
                      and o[:-1] == [n for n in names if n != o[-1]]]
    assert put_in_between, family
    assert sum(o != names for o in named) / len(named) > 0.2
    # each order it is named in is one the training search reads it in
    assert all(names in P.spoken_orders(o) for o in named), family


def test_annotated_orders_named_out_of_turn_are_offered_to_the_search_in_turn() -> None:
    # the annotator's order instructions over 3+ landmarks: more than a fifth are named in another
    # order than flown, and for each the search is offered the intent (full reward)
    from ltl_parser_node.train_general import pattern_reward
    maps = [ann.random_map(random.Random(i), i) for i in range(2)]
    matchers = {m.name: LandmarkMatcher(m.table()) for m in maps}
    examples = ann.PatternAnnotator(maps, seed=8, focus=P.ORDER_FAMILIES,
                                    focus_share=1.0).examples(150)
    checked = out_of_turn = 0
    for e in examples:
        formula = ltl.parse_postfix(e.formula)
        props = ltl.propositions(formula)
        order = list(dict.fromkeys(p for s in e.positive[0] for p in sorted(s) if p in props))
        if len(order) < 3 or len(e.formula.split()) > 64 or \
                ltl.to_postfix(P.FAMILIES[e.family].build(order)) != e.formula:
            continue  # an avoid clause, or over the parser's length
        named = mentioned_landmarks(e.utterance, matchers[e.map_name])
        checked += 1
        out_of_turn += named != order
        rewards = [pattern_reward(e, p, set(named)) for p in P.proposals(named, max_tokens=64)]
        assert max(rewards) == 1.0, e.utterance
    assert checked >= 20 and out_of_turn / checked > 0.2, (checked, out_of_turn)


def test_avoiding_a_place_until_another_is_said_with_every_verb_of_going_there() -> None:
    # "don't <go there> A until B" is the avoidance whatever the verb of going there; only a
    # verb of leaving or staying makes it a wait (a U b). Said with four verbs only (go to,
    # visit, enter, go near), the served model read an unseen one as the wait or a sequence.
    names = ["Alpha Hall", "Beta Park"]
    intent = grammar.PatternIntent("past_avoidance", tuple(names))
    texts = {grammar.render(intent, names, random.Random(i)) for i in range(3000)}
    negated = [t for t in texts if t.lower().startswith(("don't", "do not", "never", "you must"))]
    for verb in grammar.VISIT_VERBS:
        assert any(f"{verb} Alpha Hall" in t for t in negated), verb


# What may be said around the names of a list with no verb (written for this test).
LIST_WORDS = {"and", "then", "first", "followed", "by", "after", "that", "finally", "lastly",
              "next", "in", "the", "order", "i", "said", "one", "another", "this"}


def _bare(text: str, names: list[str]) -> bool:
    """Whether a phrasing is a list of the names and nothing else: no verb, no "avoid"."""
    for name in names:
        text = text.replace(name, " ")
    words = text.replace(",", " ").replace(".", " ").replace(";", " ").lower().split()
    return set(words) <= LIST_WORDS


@pytest.mark.parametrize("k", [2, 3, 5])
def test_a_list_of_places_with_no_verb_is_said_only_as_a_route(k) -> None:
    # "Alpha Hall, Beta Park, Gamma Pier" and "Alpha Hall and Beta Park" are routes in the order
    # said (grammar's docstring): a phrasing of the sequence and of no other family
    names = ["Alpha Hall", "Beta Park", "Gamma Pier", "Delta Dock", "Epsilon Inn"][:k]
    bare = {}
    for family in sorted(ann.LANG2LTL_FAMILIES + ("choice", "end_at", "stay")):
        takes = P.FAMILIES[family].takes
        if takes not in ("list", "pair") or takes == "pair" and k != 2:
            continue
        intent = grammar.PatternIntent(family, tuple(names))
        texts = {grammar.render(intent, names, random.Random(i)) for i in range(1500)}
        bare[family] = {t for t in texts if _bare(t, names)}
    assert {f for f, said in bare.items() if said} == {"sequenced_visit"}, bare
    assert ", ".join(names) in bare["sequenced_visit"]
    assert " and ".join(names) in bare["sequenced_visit"] or k > 2


def test_a_bare_share_says_that_share_of_sequences_as_bare_lists_and_no_other_family() -> None:
    names = ["Alpha Hall", "Beta Park", "Gamma Pier"]
    for k in (2, 3):
        route = grammar.PatternIntent("sequenced_visit", tuple(names[:k]))
        said = [grammar.render(route, names[:k], random.Random(i), bare_share=0.4)
                for i in range(1000)]
        assert 0.35 < sum(_bare(t, names[:k]) for t in said) / len(said) < 0.45, k
    visit = grammar.PatternIntent("visit", tuple(names))
    assert not any(_bare(grammar.render(visit, names, random.Random(i), bare_share=1.0), names)
                   for i in range(200))


def test_a_task_that_opens_with_a_name_is_not_run_on_from_an_avoid_clause() -> None:
    # "keep away from Delta and Alpha, Beta" would make the stops more avoided places
    rng = random.Random(3)
    names = ["Alpha", "Beta"]
    before_bare = {ann.said_before(rng, grammar.AVOID_BEFORE, "Alpha, Beta", names)
                   for _ in range(200)}
    assert before_bare and all(c.endswith(".") for c in before_bare), before_bare
    before_verb = {ann.said_before(rng, grammar.AVOID_BEFORE, "visit Alpha, then Beta", names)
                   for _ in range(400)}
    assert "keep away from {x} and" in before_verb


def test_focus_families_are_half_of_the_instructions() -> None:
    maps = [ann.random_map(random.Random(i), i) for i in range(2)]
    focus = ("ordered_visit", "exact_restricted_avoidance")
    examples = ann.PatternAnnotator(maps, seed=5, focus=focus).examples(200)
    share = sum(e.family in focus for e in examples) / len(examples)
    assert 0.45 < share < 0.75, share
    with pytest.raises(ValueError, match="unknown pattern families"):
        ann.PatternAnnotator(maps, seed=5, focus=("ordered", ))


def _over_two_landmarks(example: ann.PatternExample) -> bool:
    """Whether the example's task (its formula, or that less its avoid clause) is its family
    over two landmarks."""
    family, formula = P.FAMILIES[example.family], ltl.parse_postfix(example.formula)
    for task in (formula, formula[1]) if formula[0] == "&" else (formula, ):
        props = sorted(ltl.propositions(task))
        if len(props) == 2 and any(
                ltl.simplify(family.build(*((list(o), ) if family.takes == "list" else o)))
                == ltl.simplify(task) for o in itertools.permutations(props)):
            return True
    return False


def test_pairs_append_two_landmark_orders_and_reactions_to_the_same_data(tmp_path) -> None:
    common = ["--patterns", "20", "--seed", "3", "--random-maps", "2"]
    ann.main(common + ["--out", str(tmp_path / "base")])
    families = ("ordered_visit", "strictly_ordered_visit", "delayed_reaction")
    ann.main(common + ["--pairs", "30", "--pair-families", ",".join(families),
                       "--out", str(tmp_path / "more")])
    _, base = ann.read_patterns(tmp_path / "base")
    _, more = ann.read_patterns(tmp_path / "more")
    assert [e.to_json() for e in more[:20]] == [e.to_json() for e in base]
    extra = more[20:]
    assert 25 <= len(extra) <= 30 and {e.family for e in extra} == set(families)
    assert all(_over_two_landmarks(e) for e in extra)
    assert not {e.utterance for e in base} & {e.utterance for e in extra}
    with pytest.raises(SystemExit):
        ann.main(common + ["--pairs", "5", "--out", str(tmp_path / "none")])


def test_annotated_orders_of_three_or_more_are_told_from_their_misreadings() -> None:
    # the annotator passes each task's order to the traces: a strict order's examples break
    # the ordered reading, an ordered visit's break the sequence (each checked on the rows
    # without an avoid clause, the order read off a satisfying flight's first visits)
    maps = [ann.random_map(random.Random(i), i) for i in range(2)]
    misreading = {"strictly_ordered_visit": P.ordered_visit, "ordered_visit": P.sequenced_visit}
    examples = ann.PatternAnnotator(maps, seed=6, focus=tuple(misreading)).examples(120)
    checked = 0
    for e in (e for e in examples if e.family in misreading):
        formula = ltl.parse_postfix(e.formula)
        props = ltl.propositions(formula)
        order = list(dict.fromkeys(p for s in e.positive[0] for p in sorted(s) if p in props))
        if len(order) < 3 or \
                ltl.simplify(P.FAMILIES[e.family].build(order)) != ltl.simplify(formula):
            continue
        checked += 1
        wrong = misreading[e.family](order)
        assert any(P.holds(wrong, t) for t in e.negative), e.utterance
    assert checked >= 10, checked


def _saying_once(family: str) -> int:
    """How many of 3,000 renderings of the family over two landmarks say the word "once"."""
    names = ["Alpha Hall", "Beta Park"]
    intent = grammar.PatternIntent(family, tuple(names))
    return sum(" once " in f" {grammar.render(intent, names, random.Random(i))} "
               for i in range(3000))


def test_once_is_said_of_a_sequence_as_often_as_of_an_until() -> None:
    # "once you get to Alpha, go to Beta" is a sequence; when "once" was said mostly of the
    # untils ("only once you have visited Beta may you go to Alpha", "Beta only once Alpha is
    # done"), the from-scratch runs read "once at Alpha, go to Beta" as !alpha U beta
    untils = _saying_once("ordered_visit") + _saying_once("past_avoidance")
    assert _saying_once("sequenced_visit") >= untils, untils


def _one_goal_one_avoided(f: ltl.Formula) -> bool:
    """Whether f is F x & G !y: one goal, one place kept away from."""
    return (f[0] == "&" and f[1][0] == "F" and isinstance(f[1][1], str) and f[2][0] == "G"
            and f[2][1][0] == "!" and isinstance(f[2][1][1], str))


def test_one_flight_in_ten_is_one_goal_kept_away_from_one_place() -> None:
    # "go to X without flying over Y": each way of saying it with no connective reads
    # "<X> avoid <Y>", and with routes of one to four stops drawn alike, one flight in twenty
    # was one goal and one avoided place: the from-scratch runs read it as !y U x
    maps = [ann.random_map(random.Random(i), i) for i in range(3)]
    annotator = ann.PatternAnnotator(maps, seed=4)
    flights = [annotator._flight(annotator.rng.choice(maps))[1] for _ in range(1000)]
    assert sum(map(_one_goal_one_avoided, flights)) >= 85


def _words(text: str) -> str:
    """Lower-case words, each {slot} said as x, punctuation dropped."""
    return " ".join(re.findall(r"[a-z0-9']+", re.sub(r"\{[^}]*\}", " x ", text.lower())))


def _pattern_sayings() -> set[str]:
    """What the pattern writer says, as `_words`: each phrasing with each visit verb and a list
    slot said as one name, and the lists, sequences and chains that fill the list slots."""
    xs = ["{a}", "{b}", "{c}"]
    fillers = ([style(xs, random.Random(0)) for style in grammar.SEQUENCE_STYLES]
               + [style(xs) for style in grammar.BACKWARD_STYLES]
               + [style(list(zip(xs, xs[1:]))) for style in grammar.ONLY_AFTER_STYLES]
               + [grammar.list_phrase(xs, joiner, random.Random(i))
                  for joiner in ("and", "or") for i in range(9)]
               + ["{a}" + then + "{b}" for then in ann._THENS]
               + ["{b} before {a}", "{a} again before {b}", "{b} after {a}"])
    tables = (grammar.TEMPLATES, grammar.REORDERED, grammar.BARE, grammar.AVOID_AFTER)
    phrasings = [t for table in tables for ts in table.values() for t in ts] + [
        *grammar.AVOID_BEFORE, *grammar.AVOID_UNTIL_AFTER, *ann._STARTS, *ann._LANDINGS]
    return set(map(_words, fillers)) | {_words(t.replace("{v}", verb)) for t in phrasings
                                        for verb in grammar.VISIT_VERBS}


def _clauses_the_grammar_says(templates: ann.TemplateSet) -> list[str]:
    """The set's clauses (not its fillers) said inside some phrasing of the pattern writer, up
    to case, punctuation and the names of the slots (a compass heading left out)."""
    said = [f" {s} " for s in _pattern_sayings()]
    clauses = (templates.starts + templates.firsts + templates.thens + templates.reversals
               + templates.avoids_before + templates.avoids_after)
    return [c for c in clauses if any(f" {_words(c.replace('{dir}', ''))} " in s for s in said)]


def test_the_pattern_writer_says_no_clause_of_held_out_template_set_b() -> None:
    # set B is the held-out check (a serving floor) of models/helsinki and models/general, both
    # trained on this grammar's data; until session 15 the grammar said 10 of its 21 clauses
    # ("before heading to B, stop at A", ", without passing X", "departing S", "get to X"),
    # and 237 of its 300 rows used one
    assert _clauses_the_grammar_says(ann.TEMPLATES["B"]) == []
    # the check sees a clause inside a longer phrasing, with other names or another verb
    assert {"go {dir}to {place}", " and then {place}", "visit {b} after {a}",
            ", never fly over {x}"} <= set(_clauses_the_grammar_says(ann.TEMPLATES["A"]))
