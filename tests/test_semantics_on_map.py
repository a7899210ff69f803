"""On-map equivalence (`semantics.equivalent(..., exclusive=True)`): formulas compared on the
traces a map whose states hold at most one proposition can give (an OSM map: a state is one
Voronoi cell), in each step of the check, and where it is used: the readings of /ltl/result and
`ltl-eval --patterns`' second measure. A SAIL map, whose poses see several things at once,
stays strict. The formulas are written for these tests."""
from __future__ import annotations

from pathlib import Path

import pytest

from ltl_parser_node import evaluate
from ltl_parser_node.interfaces import AMBIGUITY_MARGIN, InstructionService
from ltl_parser_node.model import Candidate
from ltl_parser_node.pattern_eval import evaluate_patterns, format_patterns, read_rows
from ltl_parser_node.semantics import (MONA_AVAILABLE, all_letters, distinguishing_trace,
                                       equivalent, mona_equivalent, progression_equivalent)
from ltl_planner_node import ltl
from osm_map_server.environment import load_environment

A, B = "at_a", "at_b"
SEQUENCE = ("F", ("&", A, ("F", B)))  # a, then b (b may come at a's own step)
SEQUENCE_NEXT = ("F", ("&", A, ("X", ("F", B))))  # a, then b at a later step
NOT_B_BEFORE_A = ("U", ("!", B), A)
NOT_B_BEFORE_A_ALONE = ("U", ("!", B), ("&", A, ("!", B)))
ONE_ON_THE_MAP = [(SEQUENCE, SEQUENCE_NEXT), (NOT_B_BEFORE_A, NOT_B_BEFORE_A_ALONE)]
"""Pairs that differ only on a step where a and b hold at once."""
AFTER_A_NEVER_B = ("G", ("->", A, ("G", ("!", B))))
AFTER_A_NEXT_NEVER_B = ("G", ("->", A, ("X", ("G", ("!", B)))))
ORDERED = ("&", NOT_B_BEFORE_A, ("F", B))
NO_MONA = "needs MONA (Debian package 'mona')"


def test_pairs_differing_only_where_two_landmarks_meet_are_one_on_the_map() -> None:
    for f, g in ONE_ON_THE_MAP:
        witness = distinguishing_trace(f, g)
        assert witness is not None and any(len(letter) > 1 for letter in witness), (f, g)
        assert distinguishing_trace(f, g, exclusive=True) is None
        assert progression_equivalent(f, g) is False
        assert progression_equivalent(f, g, exclusive=True) is True
        assert not equivalent(f, g) and not equivalent(ltl.to_postfix(f), ltl.to_postfix(g))
        assert equivalent(f, g, exclusive=True)
        assert equivalent(ltl.to_postfix(f), ltl.to_postfix(g), timeout_s=0.0, exclusive=True)


@pytest.mark.skipif(not MONA_AVAILABLE, reason=NO_MONA)
def test_mona_decides_with_the_one_proposition_constraint_and_caches_each_verdict_apart() -> None:
    for f, g in ONE_ON_THE_MAP:
        assert mona_equivalent(f, g) is False  # cached first: the constrained call is another key
        assert mona_equivalent(f, g, exclusive=True) is True
        assert mona_equivalent(f, g) is False
    assert mona_equivalent(SEQUENCE, ORDERED, exclusive=True) is False


def test_recurrences_are_flown_on_lassos_so_a_patrol_is_compared_strictly() -> None:
    # on finite traces with one landmark a step, G F a & G F b (a and b at the last step) is
    # unsatisfiable: every patrol of two places would be "equivalent" to every other
    a_b, a_b_c = (ltl.conj(*(("G", ("F", p)) for p in places))
                  for places in ((A, B), (A, B, "at_c")))
    assert progression_equivalent(a_b, a_b_c, exclusive=True) is True  # the finite reading
    assert not equivalent(a_b, a_b_c, exclusive=True)
    assert not equivalent(a_b, ("G", ("F", A)), exclusive=True)


def test_a_next_after_a_is_a_step_a_flight_ending_at_a_lacks_so_on_the_map_too() -> None:
    # "after a, never b" with and without X: strictly they also differ where a and b meet, but
    # (X being strong on finite traces) also on every flight that ends at a, which a map has
    assert not equivalent(AFTER_A_NEVER_B, AFTER_A_NEXT_NEVER_B)
    witness = distinguishing_trace(AFTER_A_NEVER_B, AFTER_A_NEXT_NEVER_B, exclusive=True)
    assert witness is not None and all(len(letter) <= 1 for letter in witness)
    assert progression_equivalent(AFTER_A_NEVER_B, AFTER_A_NEXT_NEVER_B, exclusive=True) is False
    assert not equivalent(AFTER_A_NEVER_B, AFTER_A_NEXT_NEVER_B, exclusive=True)
    ends_at_a = [frozenset({B}), frozenset(), frozenset({A})]
    assert ltl.accepts(AFTER_A_NEVER_B, ends_at_a) and not ltl.accepts(AFTER_A_NEXT_NEVER_B,
                                                                        ends_at_a)
    if MONA_AVAILABLE:
        assert mona_equivalent(AFTER_A_NEVER_B, AFTER_A_NEXT_NEVER_B, exclusive=True) is False


def test_the_on_map_trace_search_never_offers_a_letter_no_cell_has() -> None:
    # a sequence of a then b, and the strict order: they differ on every kind of map
    for exclusive in (False, True):
        assert not equivalent(SEQUENCE, ORDERED, exclusive=exclusive)
        assert progression_equivalent(SEQUENCE, ORDERED, exclusive=exclusive) is False
    witness = distinguishing_trace(SEQUENCE, ORDERED, exclusive=True)
    assert witness is not None and all(len(letter) <= 1 for letter in witness)
    for seed in range(20):
        found = distinguishing_trace(AFTER_A_NEVER_B, ("G", ("!", B)), seed=seed, exclusive=True)
        assert found is not None and all(len(letter) <= 1 for letter in found)
    assert all_letters(["at_a", "at_b", "at_c"], exclusive=True) == [
        frozenset(), frozenset({"at_a"}), frozenset({"at_b"}), frozenset({"at_c"})]
    assert len(all_letters(["at_a", "at_b", "at_c"])) == 8


def test_which_maps_have_exclusive_propositions_comes_from_their_states() -> None:
    helsinki, sail = load_environment("helsinki"), load_environment("sail-grid")
    assert helsinki.exclusive_propositions and load_environment("prc").exclusive_propositions
    assert any(len(props) > 1 for _, props in sail.graph.nodes(data="props"))
    assert not sail.exclusive_propositions


class FixedReadings:
    """A parser that reads every instruction as a sequence through its landmarks in the order
    the text names them, the first spelling likelier than the second (half AMBIGUITY_MARGIN
    apart: close) and a bare visit of the last far behind: `spellings` give the two sequences."""

    def __init__(self, names: dict[str, str], spellings=(SEQUENCE, SEQUENCE_NEXT)):
        self.names, self.spellings = names, spellings

    def parse(self, text: str) -> list[Candidate]:
        lowered = text.lower()
        named = sorted((lowered.find(n.lower()), p) for p, n in self.names.items()
                       if n.lower() in lowered)
        first, second = (p for _, p in named[:2])
        spelled = [ltl.to_postfix(_renamed(f, {A: first, B: second})) for f in self.spellings]
        return [Candidate(spelled[0], -1.0), Candidate(spelled[1], -1.0 - AMBIGUITY_MARGIN / 2),
                Candidate(ltl.to_postfix(("F", second)), -4.0)]


def _renamed(f: ltl.Formula, to: dict[str, str]) -> ltl.Formula:
    if isinstance(f, str):
        return to.get(f, f)
    return (f[0], *(_renamed(a, to) for a in f[1:]))


def _service(monkeypatch, environment, spellings=(SEQUENCE, SEQUENCE_NEXT)) -> InstructionService:
    """The service as the node loads it for `environment`, with `FixedReadings` for a model."""
    monkeypatch.setattr(evaluate, "load_any_parser",
                        lambda _: FixedReadings(environment.names, spellings))
    service = InstructionService.load(Path("fixed-readings"), environment)
    assert service.load_error is None, service.load_error
    return service


def test_an_osm_map_is_not_asked_to_choose_between_readings_that_fly_alike(monkeypatch) -> None:
    helsinki = load_environment("helsinki")
    service = _service(monkeypatch, helsinki)
    assert service.exclusive_propositions
    result = service.answer("go to the Ateneum, then to Porthania")
    assert result["error"] is None and not result["ambiguous"], result
    assert result["postfix"] == "at_ateneum at_porthania F & F"  # the model's own spelling
    assert [a["postfix"] for a in result["alternatives"]] == ["at_porthania F"]
    # a shorter spelling that means the same only on the map does not replace the model's
    later = _service(monkeypatch, helsinki, (SEQUENCE_NEXT, SEQUENCE))
    kept = later.answer("go to the Ateneum, then to Porthania")
    assert kept["postfix"] == "at_ateneum at_porthania F X & F" and not kept["ambiguous"]
    # readings that do fly differently stay two, and close ones ambiguous
    ordered = _service(monkeypatch, helsinki, (SEQUENCE, ORDERED))
    told = ordered.answer("go to the Ateneum, then to Porthania")
    assert told["ambiguous"] and len(told["alternatives"]) == 2, told


def test_a_sail_map_whose_poses_see_several_things_stays_strict(monkeypatch) -> None:
    sail = load_environment("sail-grid")
    service = _service(monkeypatch, sail)
    assert not service.exclusive_propositions
    result = service.answer("walk to the chair and then to the sofa")
    assert result["error"] is None and result["ambiguous"], result
    assert [a["postfix"] for a in result["alternatives"]][0] == \
        "at_object_chair at_object_sofa F X & F"


def test_pattern_evaluation_reports_strict_and_on_map_equivalence(monkeypatch, tmp_path) -> None:
    csv = tmp_path / "rows.csv"  # rows written for this test, in Lang2LTL's columns
    csv.write_text("pattern_type,props,utterance,ltl_formula\n"
                   "later,\"['a', 'b']\",go to a and after that to b,F & a X F b\n"
                   "sequence,\"['a', 'b']\",go to a and after that to b,F & a F b\n"
                   "never,\"['a', 'b']\",go to a and after that to b,G ! a\n", encoding="utf-8")
    result = evaluate_patterns(_service(monkeypatch, load_environment("helsinki")),
                               read_rows(csv), keep_rows=True)
    assert result["exclusive_propositions"] is True
    assert (result["equivalent"], result["on_map"]) == (1, 2)
    assert result["types"]["later"]["accuracy"] == 0.0
    assert result["types"]["later"]["on_map_accuracy"] == 1.0
    assert result["types"]["never"]["on_map"] == 0
    assert result["lowest_type"] == "later" and result["lowest_type_on_map"] == "never"
    assert [(r["equivalent"], r["on_map"]) for r in result["rows"]] == [
        (False, True), (True, True), (False, False)]
    table = format_patterns(result, "test")
    assert "on-map %" in table.splitlines()[0] and table.splitlines()[-1].split()[2:4] == \
        ["33.3", "66.7"]
    strict = evaluate_patterns(_service(monkeypatch, load_environment("sail-grid")),
                               read_rows(csv))
    assert strict["exclusive_propositions"] is False and strict["on_map"] == strict["equivalent"]


def test_a_reading_too_large_to_check_on_a_random_trace_is_compared_not_raised(monkeypatch) -> None:
    # A decoded reading whose progression outgrows the limits on a short trace (test_ltl's
    # BLOW_UP, the depth limit lowered so it does within the random traces' 10 states) made
    # `equivalent` raise from its trace search: ltl-eval --patterns stopped, and the parser
    # answered an error for the instruction. Such a trace shows nothing; later steps decide.
    from test_ltl import BLOW_UP
    said = BLOW_UP.replace("at_", "at_deep_")  # propositions of its own: no progression cached
    blow_up = ltl.parse_postfix(said)
    respelled = ltl.parse_postfix(said.replace("at_deep_a F", "at_deep_a at_deep_a F X |", 1))
    assert ltl.simplify(blow_up) != ltl.simplify(respelled)  # F a spelled a | X F a
    monkeypatch.setattr(ltl, "MAX_PROGRESSION_DEPTH", 12)
    with pytest.raises(ltl.ProgressionTooLarge):
        ltl.accepts(blow_up, [frozenset()] * 5)
    assert distinguishing_trace(blow_up, respelled) is None  # equivalent: no trace tells them
    assert equivalent(blow_up, respelled, timeout_s=0) is False  # undecided without MONA
