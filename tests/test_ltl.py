"""The LTL language: forms, parsing errors, Table I progression, LTLf acceptance, the decoding
grammar, and a differential check against ltlf2dfa/MONA."""
from __future__ import annotations

import random

import pytest

from ltl_planner_node import ltl
from ltl_planner_node.ltl import FALSE, TRUE, LTLSyntaxError, parse_postfix, progress
from ltlf_reference import MONA_AVAILABLE, ReferenceFormula

A, B, C = "at_a", "at_b", "at_c"


def p(text: str) -> ltl.Formula:
    return parse_postfix(text)


# ----------------------------------------------------------------------------- forms

def test_slug_and_proposition() -> None:
    assert ltl.slug("Café Pamplona") == "cafe_pamplona"
    assert ltl.proposition("  MIT Museum! ") == "at_mit_museum"
    assert ltl.proposition("Helsingin päärautatieasema") == "at_helsingin_paarautatieasema"
    with pytest.raises(ValueError, match="no letters"):
        ltl.proposition("---")


@pytest.mark.parametrize("postfix", [
    "at_mit_museum at_middlesex_lounge F & at_bytes ! G &",
    "at_a at_b at_c F & F &",
    "at_a at_b U", "at_a X X ! true |", "false at_a ! G at_b F & |", "at_a",
])
def test_postfix_round_trip_is_exact(postfix: str) -> None:
    assert ltl.to_postfix(p(postfix)) == postfix


def test_operand_order_follows_the_paper() -> None:
    assert p("at_a at_b F &") == ("&", A, ("F", B))
    assert p("at_a at_b U") == ("U", A, B)


def test_infix_is_readable_and_parenthesised() -> None:
    f = p("at_mit_museum at_middlesex_lounge F & at_bytes ! G &")
    assert ltl.to_infix(f) == "(at_mit_museum & F at_middlesex_lounge) & G !at_bytes"
    assert ltl.to_infix(p("at_a at_b | G")) == "G (at_a | at_b)"
    assert ltl.to_infix(p("at_a at_b & !")) == "!(at_a & at_b)"


@pytest.mark.parametrize("text, message, position", [
    ("", "empty formula", None),
    ("   ", "empty formula", None),
    ("at_a &", "needs two operands", 1),
    ("F", "missing its operand", 0),
    ("at_a at_b", "2 operands left over", None),
    ("at_a bogus F", "unknown token", 1),
    ("at_Museum", "unknown token", 0),
    ("at_a at_b F & |", "needs two operands", 4),
])
def test_malformed_postfix_names_token_and_position(text: str, message: str,
                                                    position: int | None) -> None:
    with pytest.raises(LTLSyntaxError, match=message) as err:
        p(text)
    assert err.value.position == position
    if position is not None:
        assert str(position) in str(err.value) and err.value.token in str(err.value)


# ----------------------------------------------------------------------------- Table I

@pytest.mark.parametrize("formula, state, expected", [
    (TRUE, {A}, TRUE),                                   # prog(true) = true
    (FALSE, {A}, FALSE),                                 # prog(false) = false
    (A, {A}, TRUE),                                      # prog(p) = true if p in state
    (A, {B}, FALSE),                                     #         = false otherwise
    (("!", A), {B}, TRUE),                               # prog(!f) = !prog(f)
    (("&", A, B), {A}, FALSE),                           # prog(f & g) = prog(f) & prog(g)
    (("|", A, B), {B}, TRUE),                            # prog(f | g) = prog(f) | prog(g)
    (("X", ("F", A)), {B}, ("F", A)),                    # prog(X f) = f
    (("F", A), {A}, TRUE),                               # prog(F f) = prog(f) | F f
    (("F", A), {B}, ("F", A)),
    (("G", A), {A}, ("G", A)),                           # prog(G f) = prog(f) & G f
    (("G", A), {B}, FALSE),
    (("U", A, B), {B}, TRUE),                            # prog(f U g) = prog(g) | (prog(f) & f U g)
    (("U", A, B), {A}, ("U", A, B)),
    (("U", A, B), {C}, FALSE),
])
def test_progression_table_one(formula, state, expected) -> None:
    assert progress(formula, state) == expected


def test_progression_simplifies_and_is_canonical() -> None:
    f = p("at_a at_b F & at_c ! G &")
    after_a = progress(f, {A})
    assert after_a == ("&", ("F", B), ("G", ("!", C)))
    assert progress(after_a, set()) == after_a  # nothing new: same hashable state
    assert progress(after_a, {C}) == FALSE
    assert progress(p("at_a F at_b F & at_c F &"), set()) == ("&", ("F", A), ("F", B), ("F", C))
    assert progress(p("at_a at_b F & at_b at_a F & |"), {A}) == ("F", B)


# ----------------------------------------------------------------------------- LTLf acceptance

@pytest.mark.parametrize("postfix, trace, expected", [
    # the paper's sequence form: start, then b, then c
    ("at_a at_b at_c F & F &", [{A}, {B}, {C}], True),
    ("at_a at_b at_c F & F &", [{A}, {C}, {B}], False),
    ("at_a at_b at_c F & F &", [{A}, set(), {B}, set(), {C}], True),
    # avoidance holds at every step, including the first and the last
    ("at_b F at_c ! G &", [{A}, {B}], True),
    ("at_b F at_c ! G &", [{A}, {C}, {B}], False),
    ("at_b F at_c ! G &", [{C}, {B}], False),
    ("at_b F at_c ! G &", [{A}, {B}, {C}], False),
    # until: not b until c
    ("at_b ! at_c U", [{A}, {C}, {B}], True),
    ("at_b ! at_c U", [{A}, {B}, {C}], False),
    # end semantics: X, F, U are false at the end of the trace, G true
    ("at_a X", [{A}], False),
    ("at_a F", [{B}], False),
    ("at_b at_a U", [{B}], False),
    ("at_a ! G", [{B}, {C}], True),
    ("at_a G X", [{A}], False),
    ("at_a X !", [{A}], True),
])
def test_finite_trace_acceptance(postfix: str, trace, expected: bool) -> None:
    assert ltl.accepts(p(postfix), trace) is expected


def test_empty_trace_is_rejected() -> None:
    with pytest.raises(ValueError):
        ltl.accepts(A, [])


# ----------------------------------------------------------------------------- decoding grammar

def test_next_tokens_enforce_one_formula_within_budget() -> None:
    props = [A, B]
    allowed, complete = ltl.next_tokens([], 3, props)
    assert complete is False and set(props) <= allowed and not allowed & set(ltl.OPERATORS)
    allowed, complete = ltl.next_tokens([A], 3, props)
    assert complete is True and set(ltl.UNARY) <= allowed and not allowed & set(ltl.BINARY)
    allowed, complete = ltl.next_tokens([A, B], 3, props)
    assert allowed == frozenset(ltl.BINARY)  # only a binary operator completes in one token
    allowed, _ = ltl.next_tokens([A], 1, props)
    assert allowed == frozenset()


def test_random_constrained_walks_always_complete() -> None:
    rng = random.Random(7)
    props = [A, B, C, "true", "false"]
    for _ in range(2000):
        budget = rng.randint(1, 12)
        prefix: list[str] = []
        while True:
            allowed, complete = ltl.next_tokens(prefix, budget, props)
            if complete and (not allowed or rng.random() < 0.3):
                break
            assert allowed, f"dead end at {prefix} with budget {budget}"
            prefix.append(rng.choice(sorted(allowed)))
        assert len(prefix) <= budget
        assert ltl.to_postfix(p(prefix)) == " ".join(prefix)


def test_describe_reads_back_in_english() -> None:
    f = p("at_mit_museum at_middlesex_lounge F & at_bytes ! G &")
    names = {"at_mit_museum": "MIT Museum", "at_middlesex_lounge": "Middlesex Lounge",
             "at_bytes": "Bytes"}
    assert ltl.describe(f, names) == (
        "at MIT Museum, then eventually at Middlesex Lounge, and never at Bytes")
    assert ltl.describe(p("at_a at_b F & F at_c ! G &")) == (
        "eventually at a, then eventually at b, and never at c")
    assert ltl.describe(p("at_a at_b G F & F")) == "eventually at a, then ending at b"


# ----------------------------------------------------------------------------- differential

def random_formula(rng: random.Random, depth: int) -> ltl.Formula:
    if depth == 0 or rng.random() < 0.25:
        return rng.choice([A, B, C, A, B, C, TRUE, FALSE])
    op = rng.choice(ltl.OPERATORS)
    if op in ltl.UNARY:
        return (op, random_formula(rng, depth - 1))
    return (op, random_formula(rng, depth - 1), random_formula(rng, depth - 1))


def random_trace(rng: random.Random) -> list[set[str]]:
    return [{q for q in (A, B, C) if rng.random() < 0.35} for _ in range(rng.randint(1, 6))]


@pytest.mark.skipif(not MONA_AVAILABLE, reason="needs MONA (Debian package 'mona')")
def test_agrees_with_ltlf2dfa_on_random_formulas_and_traces() -> None:
    rng = random.Random(2020)
    disagreements = []
    checked = 0
    for _ in range(2000):
        f = random_formula(rng, rng.randint(1, 4))
        reference = ReferenceFormula(f)
        for _ in range(10):
            trace = random_trace(rng)
            checked += 1
            if reference.accepts(trace) != ltl.accepts(f, trace):
                disagreements.append((ltl.to_postfix(f), trace))
    assert checked == 20000
    assert not disagreements, f"{len(disagreements)} disagreements, e.g. {disagreements[:3]}"


def test_constants_fold_under_temporal_operators() -> None:
    assert ltl.simplify(p("true G")) == TRUE and ltl.simplify(p("false F")) == FALSE
    assert ltl.simplify(p("true at_a U")) == ("F", A)
    assert ltl.simplify(p("at_a true U")) == TRUE
    assert ltl.simplify(p("at_a F F")) == ("F", A)
    assert ltl.simplify(p("true X")) == ("X", TRUE)  # at the last state X true is false


def test_progressions_of_nested_until_stay_finite() -> None:
    g = ltl.simplify(p("at_a at_b & F G true G at_a at_c U U at_c at_a & G U U"))
    seen = set()
    for _ in range(20):
        g = progress(g, set())
        seen.add(g)
    assert len(seen) <= 2


def test_recurrence_and_persistence_coincide_on_finite_traces() -> None:
    assert ltl.simplify(p("at_a F G")) == ("F", ("G", A))
    assert ltl.simplify(p("at_a F F G G F F G")) == ("F", ("G", A))
    for trace in ([{A}], [{B}, {A}], [{A}, {B}], [{A}, {A}, {B}, {A}]):
        assert ltl.accepts(p("at_a F G"), trace) == ltl.accepts(p("at_a G F"), trace) \
            == (A in trace[-1])
