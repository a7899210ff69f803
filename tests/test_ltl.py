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


# A decoded candidate's shape that stalled a training run inside `accepts` (runs/hel-h1, epoch 2):
# seven disjunctions side by side are past MAX_CLAUSES, so the normal form gives up at every
# step, and the until's progression adds two levels to the formula at every state (58 tokens,
# within the decoder's 64).
BLOW_UP = ("at_a F at_b F | at_c F U at_d F at_e F | & at_f F at_g F | & at_h F at_a at_b & F | & "
           "at_d at_e & F at_f at_g & F | & at_a at_h & F at_b at_c & F | & at_c at_d & F "
           "at_e at_h & F | &")


def test_a_progression_that_grows_without_end_stops_with_a_typed_error_in_bounded_time() -> None:
    import time
    formula, trace = p(BLOW_UP), [set()] * 600  # a long flight over no landmark
    started = time.process_time()
    with pytest.raises(ltl.ProgressionTooLarge, match="grows past"):
        ltl.accepts(formula, trace)
    with pytest.raises(ltl.ProgressionTooLarge):
        ltl.is_run(formula, trace)
    assert time.process_time() - started < 5.0
    assert ltl.formula_depth(ltl.progress(formula, set())) < 20  # one step is small
    assert not ltl.too_large(formula)
    assert ltl.too_large(_nested(ltl.MAX_PROGRESSION_DEPTH + 1))
    assert not ltl.too_large(_nested(ltl.MAX_PROGRESSION_DEPTH))


def _nested(levels: int) -> ltl.Formula:
    f: ltl.Formula = A
    for _ in range(levels - 1):
        f = ("F", f)
    return f


# ----------------------------------------------------------------------------- decoding grammar

def next_tokens(prefix: list[str], budget: int,
                operands: list[str]) -> tuple[frozenset[str], bool]:
    """What the decoder allows after a postfix prefix within `budget` tokens, built from the
    grammar it uses (ltl.token_kind, ltl.DEPTH_CHANGE, ltl.allowed_kinds), and whether the
    prefix is one whole formula (so it may stop)."""
    depth = sum(ltl.DEPTH_CHANGE[ltl.token_kind(t)] for t in prefix)
    kinds = ltl.allowed_kinds(depth, budget - len(prefix))
    allowed = {t for t in (*operands, *ltl.OPERATORS) if ltl.token_kind(t) in kinds}
    return frozenset(allowed), depth == 1


def test_next_tokens_enforce_one_formula_within_budget() -> None:
    props = [A, B]
    allowed, complete = next_tokens([], 3, props)
    assert complete is False and set(props) <= allowed and not allowed & set(ltl.OPERATORS)
    allowed, complete = next_tokens([A], 3, props)
    assert complete is True and set(ltl.UNARY) <= allowed and not allowed & set(ltl.BINARY)
    allowed, complete = next_tokens([A, B], 3, props)
    assert allowed == frozenset(ltl.BINARY)  # only a binary operator completes in one token
    allowed, _ = next_tokens([A], 1, props)
    assert allowed == frozenset()


def test_random_constrained_walks_always_complete() -> None:
    rng = random.Random(7)
    props = [A, B, C, "true", "false"]
    for _ in range(2000):
        budget = rng.randint(1, 12)
        prefix: list[str] = []
        while True:
            allowed, complete = next_tokens(prefix, budget, props)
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
        "from MIT Museum, eventually at Middlesex Lounge, and never at Bytes")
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


def test_an_until_that_waits_again_for_its_own_target_folds() -> None:
    # the served Helsinki parser once read "visit A but not before P" as ((!a U p) U p) U p
    assert ltl.simplify(p("at_a ! at_b U at_b U at_b U")) == ("U", ("!", A), B)
    for strong, weak in (("U", "W"), ("R", "M")):  # the outer one is strong if either is
        for inner, outer in ((strong, strong), (strong, weak), (weak, strong), (weak, weak)):
            folded = ltl.simplify((outer, (inner, A, B), B))
            assert folded == (strong if strong in (inner, outer) else weak, A, B)
            rng = random.Random(inner + outer)
            for _ in range(300):
                trace = [set(rng.sample([A, B], rng.randint(0, 2)))
                         for _ in range(rng.randint(1, 6))]
                assert ltl.accepts((outer, (inner, A, B), B), trace) == ltl.accepts(folded, trace)
    assert ltl.simplify(p("at_a at_b U at_c U")) == ("U", ("U", A, B), "at_c")  # other target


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


# ----------------------------------------------------------------------------- implication, release

@pytest.mark.parametrize("postfix", ["at_a at_b ->", "at_a at_b <->", "at_a at_b R",
                                     "at_a at_b M", "at_a at_b W", "at_a at_b -> G at_c F <->"])
def test_new_operators_round_trip(postfix: str) -> None:
    assert ltl.to_postfix(p(postfix)) == postfix


def test_new_operators_in_infix() -> None:
    assert ltl.to_infix(p("at_a at_b F -> G")) == "G (at_a -> F at_b)"
    assert ltl.to_infix(p("at_a at_b X <-> G")) == "G (at_a <-> X at_b)"
    assert ltl.to_infix(p("at_a at_b M")) == "at_a M at_b"


@pytest.mark.parametrize("postfix, trace, expected", [
    ("at_a at_b R", [{B}, {B}], True),            # b forever: never released
    ("at_a at_b R", [{B}, {A, B}, {C}], True),    # released at the a (which has b too)
    ("at_a at_b R", [{B}, {A}], False),           # b must hold at the releasing state
    ("at_a at_b M", [{B}, {B}], False),           # strong: a must come
    ("at_a at_b M", [{B}, {A, B}], True),
    ("at_a at_b W", [{A}, {A}], True),            # weak: a forever will do
    ("at_a at_b W", [{A}, {C}], False),
    ("at_a at_b W", [{A}, {B}], True),
    ("at_a at_b F -> G", [{A}, {B}], True),       # whenever a, b later
    ("at_a at_b F -> G", [{B}, {A}], False),
    ("at_a at_b F -> G", [{C}], True),            # vacuous: never at a
    ("at_a at_b X <-> G", [{A}, {B}, {C}], True),
    ("at_a at_b X <-> G", [{A}, {C}], False),
])
def test_new_operators_on_finite_traces(postfix: str, trace, expected: bool) -> None:
    assert ltl.accepts(p(postfix), trace) is expected


def test_new_operators_simplify_and_progress() -> None:
    assert ltl.simplify(p("at_a at_b ->")) == ("|", ("!", A), B)
    assert ltl.simplify(p("at_a false W")) == ("G", A)
    assert ltl.simplify(p("false at_b R")) == ("G", B)
    assert ltl.simplify(p("true at_b R")) == B
    assert ltl.simplify(p("at_a true M")) == ("F", A)
    assert ltl.simplify(p("at_a at_b U !")) == ("!", ("U", A, B))  # no R brought in
    assert progress(("R", A, B), {B}) == ("R", A, B)      # b now, still to be released
    assert progress(("R", A, B), {A, B}) == TRUE          # released
    assert progress(("M", A, B), {A}) == FALSE            # b must hold meanwhile
    assert progress(("W", A, B), {A}) == ("W", A, B)


# ----------------------------------------------------------------------------- Lang2LTL prefix

LANG2LTL = {"a": A, "b": B, "c": C}


def test_parse_prefix_reads_the_lang2ltl_notation() -> None:
    read = lambda text: ltl.parse_prefix(text, LANG2LTL)  # noqa: E731
    assert read("& F a F b") == ("&", ("F", A), ("F", B))
    assert read("F & a F b") == ("F", ("&", A, ("F", B)))
    assert read("U ! b a") == ("U", ("!", B), A)              # !b U a: b not before a
    assert read("G i a F b") == ("G", ("->", A, ("F", B)))
    assert read("G e a X b") == ("G", ("<->", A, ("X", B)))
    assert read("M a | ! a G ! a") == ("M", A, ("|", ("!", A), ("G", ("!", A))))
    assert read("& at_a F true") == ("&", A, ("F", TRUE))      # propositions pass through


@pytest.mark.parametrize("text, message, position", [
    ("", "empty formula", None),
    ("& F a", "needs two operands", 0),
    ("F", "missing its operand", 0),
    ("F a b", "2 operands left over", None),
    ("& F a F q", "no proposition given for this placeholder", 4),
])
def test_parse_prefix_errors_name_token_and_position(text: str, message: str,
                                                     position: int | None) -> None:
    with pytest.raises(LTLSyntaxError, match=message) as err:
        ltl.parse_prefix(text, LANG2LTL)
    assert err.value.position == position


def test_every_lang2ltl_formula_parses_and_reads_back() -> None:
    from lang2ltl_patterns import PLACEHOLDERS, extra_patterns, file_patterns
    from ros_graph import shared_data
    patterns = file_patterns(shared_data("lang2ltl-symbolic"))
    for count in range(1, 6):
        patterns.update(extra_patterns(count))
    placeholders = {q: f"at_{q}" for q in PLACEHOLDERS}
    assert len({family for family, _ in patterns}) == 19  # 15 in the file, 4 added
    for (family, _), text in patterns.items():
        f = ltl.parse_prefix(text, placeholders)
        assert ltl.parse_postfix(ltl.to_postfix(f)) == f
        assert ltl.describe(f)
        assert ltl.semantics(f) == (ltl.INFINITE if "patrol" in family
                                    or family == "delayed_reaction" else ltl.FINITE), family


@pytest.mark.skipif(not MONA_AVAILABLE, reason="needs MONA (Debian package 'mona')")
def test_lang2ltl_formulas_agree_with_ltlf2dfa() -> None:
    from lang2ltl_patterns import PLACEHOLDERS, file_patterns
    from ros_graph import shared_data
    placeholders = {q: f"at_{q}" for q in PLACEHOLDERS}
    rng = random.Random(12)
    props = [f"at_{q}" for q in PLACEHOLDERS]
    for (family, count), text in file_patterns(shared_data("lang2ltl-symbolic")).items():
        if count > 3:
            continue  # MONA's automata for the 4- and 5-fold counts take minutes
        f = ltl.parse_prefix(text, placeholders)
        reference = ReferenceFormula(f)
        for _ in range(40):
            trace = [{q for q in props if rng.random() < 0.3} for _ in range(rng.randint(1, 8))]
            assert reference.accepts(trace) == ltl.accepts(f, trace), (family, count, trace)


# ----------------------------------------------------------------------------- semantics

@pytest.mark.parametrize("postfix, expected", [
    ("at_a F", ltl.FINITE), ("at_a at_b F & F at_c ! G &", ltl.FINITE),
    ("at_a G F", ltl.FINITE),                    # F G a: reach a and stay, as a landing does
    ("at_a X at_b -> G", ltl.FINITE),            # prompt reaction: met in a finite flight
    ("at_a F G", ltl.INFINITE), ("at_a F G at_b F G &", ltl.INFINITE),
    ("at_a at_b F -> G", ltl.INFINITE),          # response
    ("at_a at_b F & F G", ltl.INFINITE),         # sequenced patrol
    ("at_a ! G ! G", ltl.INFINITE),              # !G !G a = G F a
    ("false at_a F R", ltl.INFINITE),            # false R F a = G F a
    ("at_a at_b U G", ltl.INFINITE),
])
def test_semantics_follow_recurrence(postfix: str, expected: str) -> None:
    assert ltl.semantics(p(postfix)) == expected


def test_infinite_reading_keeps_recurrence() -> None:
    assert ltl.nnf(p("at_a F G")) == ("G", ("F", A))       # not F G a: that is LTLf's rule
    assert ltl.nnf(p("at_a at_b F -> G")) == ("G", ("|", ("!", A), ("F", B)))
    assert ltl.nnf(p("at_a X !")) == ("X", ("!", A))        # X is self-dual on infinite traces
    assert ltl.nnf(p("at_a at_b M")) == ("U", B, ("&", A, B))


@pytest.mark.parametrize("postfix, prefix, cycle, expected", [
    ("at_a F G at_b F G &", [], [{A}, {B}], True),
    ("at_a F G at_b F G &", [{A}, {B}], [{A}], False),      # b only in the prefix
    ("at_a F G", [{B}], [{A}], True),                        # staying at a: G F a
    ("at_a at_b F -> G", [{A}], [{C}], False),               # the a is never answered
    ("at_a at_b F -> G", [{A}, {B}], [{C}], True),
    ("at_a at_b F -> G", [], [{A}, {C}, {B}], True),
    ("at_a at_b F & F G", [], [{B}, {A}], True),             # a then b, again and again
    ("at_a F", [{B}], [{B}], False),
])
def test_accepts_lasso(postfix: str, prefix, cycle, expected: bool) -> None:
    assert ltl.accepts_lasso(p(postfix), prefix, cycle) is expected


def test_a_flight_that_ends_is_no_run_of_a_recurrence() -> None:
    # "go to a" flown and ended at a: LTLf accepts the patrol reading G F a ("a at the last
    # step"), the planner's semantics does not; the visit is still a run, and a lasso still
    # patrols
    go_to_a = [{B}, {C}, {A}]
    assert ltl.accepts(p("at_a F G"), go_to_a)                    # accepts stays LTLf
    assert not ltl.is_run(p("at_a F G"), go_to_a)
    assert not ltl.is_run(p("at_a at_b F -> G"), [{C}])           # a response: infinite too
    assert ltl.is_run(p("at_a F"), go_to_a)
    assert not ltl.is_run(p("at_b F"), [{A}])
    assert ltl.is_run(p("at_a F G"), [{B}], [{A}, {C}])
    assert not ltl.is_run(p("at_a F G"), go_to_a, [{C}])


def test_lasso_acceptance_agrees_with_the_fixpoint_reference() -> None:
    from ltl_lasso_reference import holds_on_lasso
    rng = random.Random(2024)
    disagreements = []
    for _ in range(3000):
        f = random_formula(rng, rng.randint(1, 4))
        prefix = random_trace(rng)[:rng.randint(0, 3)]
        cycle = random_trace(rng)[:3]
        if holds_on_lasso(f, prefix, cycle) != ltl.accepts_lasso(f, prefix, cycle):
            disagreements.append((ltl.to_postfix(f), prefix, cycle))
    assert not disagreements, f"{len(disagreements)} disagreements, e.g. {disagreements[:3]}"


def test_acceptance_step_wraps_when_every_goal_is_met() -> None:
    goals = (("F", A), ("F", B))
    assert ltl.acceptance_step(0, frozenset({("F", B)}), goals) == (1, False)
    assert ltl.acceptance_step(1, frozenset(), goals) == (0, True)
    assert ltl.acceptance_step(0, frozenset(goals), goals) == (0, False)
    assert ltl.acceptance_step(0, frozenset(), ()) == (0, True)  # nothing to wait for


# ----------------------------------------------------------------------------- read-back

def test_describe_reads_patrols_and_reactions() -> None:
    names = {"at_ateneum": "Ateneum", "at_kinopalatsi": "Kinopalatsi", "at_porthania": "Porthania"}
    patrol = p("at_ateneum F G at_kinopalatsi F G &")
    assert ltl.describe(patrol, names) == "patrol Ateneum and Kinopalatsi"
    assert ltl.describe(p("at_ateneum at_kinopalatsi F & F G at_porthania ! G &"), names) == (
        "patrol Ateneum, then Kinopalatsi, and never at Porthania")
    assert ltl.describe(p("at_a at_b F -> G")) == "whenever at a, eventually at b"
    assert ltl.describe(p("at_a F")) == "eventually at a"
    assert ltl.describe(p("at_a at_b | at_c M")) == "at c up to and including (at a or at b)"


@pytest.mark.parametrize("postfix, said", [
    # G (!a | f), the form simplify writes for G (a -> f): a trigger, not "always not at a or"
    ("at_p ! at_a F | G", "whenever at p, eventually at a"),
    ("at_k X at_p ! | G", "whenever at p, next, at k"),
    # an always under a trigger holds from then on, not "always never"
    ("at_a ! G at_p ! | G", "whenever at p, never at a from then on"),
    ("at_a ! G F", "from some point on, never at a"),
    ("at_a ! at_b U", "keep out of a until at b"),
    ("at_a at_b U", "stay at a until at b"),
    # nested untils in parentheses, so that "a until b until c" is not read two ways
    ("at_a ! at_a at_a ! at_b U U U", "keep out of a until (stay at a until (keep out of a until "
                                      "at b))"),
    ("at_a at_b | F", "eventually (at a or at b)"),
    ("at_a", "start at a"),
    ("at_a ! at_b ! at_a U &", "start not at a, keep out of b until at a"),
])
def test_describe_reads_triggers_untils_and_starts_plainly(postfix, said) -> None:
    assert ltl.describe(p(postfix)) == said


def test_describe_composes_the_tasks_a_phrasing_knows() -> None:
    """A phrasing reads whole tasks; describe says the start, the task and the constraints
    (never at X, keep out of X until ...) around them, in one sentence."""
    def phrase(f: ltl.Formula, name) -> str | None:
        return {p("at_a F at_b F &"): f"visit {name('at_a')} and {name('at_b')}",
                p("at_c ! G"): f"never fly over {name('at_c')}"}.get(f)
    names = {"at_a": "A", "at_b": "B", "at_c": "C", "at_d": "D"}
    f = p("at_d at_a F & at_b F & at_c ! G &")
    assert ltl.describe(f, names, phrase=phrase) == "from D, visit A and B, and never fly over C"
    f = p("at_a F at_b F & at_c ! at_a U &")
    assert ltl.describe(f, names, phrase=phrase) == (
        "visit A and B, and keep out of C until at A")
    assert ltl.describe(p("at_c ! G"), names, phrase=phrase) == "never fly over C"


def test_simplify_brings_in_no_operator_the_formula_lacks() -> None:
    """A parser that writes only ! F G & | U must read back (merged n-best) in those: simplify
    may swap F and G (their duality) but never brings R, M, W, -> or X."""
    rng = random.Random(5)
    parser_ops = {"!", "F", "G", "&", "|", "U"}
    def ops(f):
        return set() if isinstance(f, str) or len(f) == 1 else \
            {f[0]}.union(*(ops(a) for a in f[1:]))
    for _ in range(3000):
        f = random_formula(rng, 4)
        if ops(f) <= parser_ops:
            assert ops(ltl.simplify(f)) <= parser_ops, ltl.to_postfix(f)


# ----------------------------------------------------------------------------- redundancy

def test_implies_sees_entailment_through_temporal_operators() -> None:
    assert ltl.implies(p("at_a F at_b ! & F"), p("at_a F"))  # F (F a & !b) entails F a
    assert ltl.implies(p("at_a G"), p("at_a F"))
    assert ltl.implies(p("at_a at_b | F"), p("at_b F at_a F |"))  # F (a | b) = F a | F b
    assert ltl.implies(p("at_a at_b U"), p("at_b F"))
    assert ltl.implies(p("at_b at_a & G"), p("at_a G at_b G &"))
    assert not ltl.implies(p("at_a F"), p("at_a F at_b ! & F"))
    assert not ltl.implies(p("at_a F"), p("at_a G"))
    assert not ltl.implies(p("at_a F at_b ! G &"), p("at_b G"))


def test_what_implies_shows_holds_on_finite_and_infinite_traces() -> None:
    from ltl_lasso_reference import holds_on_lasso
    rng = random.Random(13)
    shown = wrong = 0
    for _ in range(6000):
        f, g = random_formula(rng, rng.randint(1, 3)), random_formula(rng, rng.randint(1, 3))
        f = rng.choice([f, ("&", f, g), ("G", f), ("F", ("&", f, g))])
        g = rng.choice([g, ("F", g), ("|", g, f)])
        if f == g or not ltl.implies(f, g):
            continue
        shown += 1
        for _ in range(10):
            trace, cycle = random_trace(rng), random_trace(rng)[:3]
            if ltl.accepts(f, trace) and not ltl.accepts(g, trace):
                wrong += 1
            if holds_on_lasso(f, trace[:2], cycle) and not holds_on_lasso(g, trace[:2], cycle):
                wrong += 1
    assert shown > 1000 and wrong == 0


@pytest.mark.parametrize("op, operands", [
    ("&", ["at_a F", "at_a F at_b ! & F"]),  # the decoder's old favourite
    ("|", ["at_a", "at_a"]), ("&", ["at_a", "at_a !"]), ("U", ["at_a", "at_a at_b |"]),
    ("F", ["at_a F at_b F |"]), ("G", ["at_a G"]), ("!", ["at_a !"]), ("F", ["at_a G F"]),
])
def test_redundant_nodes_say_no_more_than_an_operand(op: str, operands: list[str]) -> None:
    assert ltl.redundant(op, *map(p, operands))


@pytest.mark.parametrize("op, operands", [
    ("&", ["at_a F", "at_b ! G"]), ("U", ["at_b !", "at_a"]), ("|", ["at_a F", "at_b F"]),
    ("G", ["at_a F"]), ("F", ["at_a G"]), ("F", ["at_a at_b ! &"]), ("!", ["at_a F"]),
])
def test_nodes_that_add_something_are_not_redundant(op: str, operands: list[str]) -> None:
    assert not ltl.redundant(op, *map(p, operands))


def test_a_redundant_node_accepts_what_one_of_its_operands_accepts() -> None:
    rng = random.Random(31)
    found = 0
    for _ in range(4000):
        op = rng.choice(["&", "|", "U", "F", "G", "!"])
        operands = [random_formula(rng, rng.randint(0, 2)) for _ in range(1 if op in "FG!" else 2)]
        if rng.random() < 0.5 and op in "&|U":  # often a near-duplicate, as a decoder writes
            operands[1] = rng.choice([("F", ("&", operands[0], operands[1])), operands[0]])
        if not ltl.redundant(op, *operands):
            continue
        found += 1
        node = (op, *operands)
        traces = [random_trace(rng) for _ in range(30)]
        negated = [g[1] for g in map(ltl.simplify, operands) if g[0:1] == ("!",)]  # !!f is f
        said = [tuple(ltl.accepts(f, t) for t in traces)
                for f in (*operands, *negated, TRUE, FALSE)]
        assert tuple(ltl.accepts(node, t) for t in traces) in said, ltl.to_postfix(node)
    assert found > 500


def test_every_formula_cache_is_bounded_so_a_long_running_node_keeps_its_memory() -> None:
    cached = [f for f in vars(ltl).values() if callable(getattr(f, "cache_parameters", None))]
    assert len(cached) >= 8
    unbounded = [f.__name__ for f in cached if f.cache_parameters()["maxsize"] is None]
    assert not unbounded
    ltl.simplify.cache_clear()
    for i in range(ltl.CACHE_SIZE + 10):  # more distinct formulas than the cache may hold
        ltl.simplify(("&", f"at_l{i}", ("F", "at_l0")))
    assert ltl.simplify.cache_info().currsize == ltl.CACHE_SIZE
