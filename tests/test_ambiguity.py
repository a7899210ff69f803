"""/ltl/result "ambiguous": raised when a reading that would fly otherwise is nearly as likely
as the best, not when two spellings of one mission are (`semantics.fly_alike`,
`interfaces.rival_gap`). The instructions are written for these tests."""
from __future__ import annotations

import pytest

from ltl_parser_node.interfaces import (AMBIGUITY_MARGIN, InstructionService, Meaning,
                                        model_dir_for, parse_result, rival_gap)
from ltl_parser_node.locations import models_dir
from ltl_parser_node.model import Candidate
from ltl_parser_node.semantics import fly_alike, named_start
from ltl_planner_node import ltl
from osm_map_server.environment import load_environment

NAMES = {"at_a": "A", "at_b": "B", "at_c": "C"}
REACH, END, PATROL = "at_b F", "at_b G F", "at_b F G"
FROM_A, VIA_A, ANY_ORDER = "at_a at_b F &", "at_a at_b F & F", "at_a F at_b F &"


def test_reaching_and_ending_at_a_place_are_one_mission() -> None:
    assert fly_alike(REACH, END) and fly_alike(VIA_A, "at_a at_b G F & F")
    assert not fly_alike(REACH, PATROL)  # a patrol is flown on a lasso
    assert not fly_alike(VIA_A, ANY_ORDER)  # B may come first
    # once at B the flight stops either way, but only the first fences C off the vehicle
    assert not fly_alike("at_b F at_c ! G &", "at_b F at_c ! at_b U &")
    result = parse_result("r", "fly to B and land there",
                          [Candidate(END, -1.0), Candidate(REACH, -1.05)], NAMES)
    assert result["postfix"] == END and not result["ambiguous"], result
    assert result["alternatives"] == []


def test_readings_that_fly_alike_from_the_start_they_name_are_not_ambiguous() -> None:
    assert named_start(FROM_A, VIA_A) == "at_a" and named_start(VIA_A, ANY_ORDER) is None
    readings = [Meaning(FROM_A, -1.0), Meaning(VIA_A, -1.1), Meaning(ANY_ORDER, -1.2),
                Meaning("at_a at_c F &", -1.3)]
    assert rival_gap(readings, exclusive=True) == pytest.approx(0.3)  # to C is the rival
    result = parse_result("r", "from A go to B", [Candidate(FROM_A, -1.0),
                                                  Candidate(VIA_A, -1.1)], NAMES, exclusive=True)
    assert not result["ambiguous"]
    assert [a["postfix"] for a in result["alternatives"]] == [VIA_A]  # elsewhere it differs


def test_a_rival_counts_within_the_margin_only() -> None:
    close = [Meaning(VIA_A, -1.0), Meaning(ANY_ORDER, -1.0 - AMBIGUITY_MARGIN / 2)]
    far = [Meaning(VIA_A, -1.0), Meaning(ANY_ORDER, -1.0 - 1.5 * AMBIGUITY_MARGIN)]
    assert rival_gap(close) < AMBIGUITY_MARGIN <= rival_gap(far)
    assert rival_gap([Meaning(VIA_A, -1.0)]) == float("inf")


@pytest.fixture(scope="module")
def helsinki_service() -> InstructionService:
    """The parser the Helsinki default serves (models/helsinki), as the node loads it."""
    env = load_environment("helsinki")
    model = model_dir_for("helsinki", models_dir())
    if not (model / "config.json").is_file():
        pytest.fail(f"{model} is missing")
    service = InstructionService.load(model, env)
    assert service.load_error is None, service.load_error
    return service


def test_an_instruction_read_confidently_is_not_flagged(helsinki_service) -> None:
    sure = helsinki_service.answer("go to the Ateneum, then Porthania, and never fly over "
                                   "Kinopalatsi")
    assert sure["infix"] == "F (at_ateneum & F at_porthania) & G !at_kinopalatsi", sure
    assert not sure["ambiguous"], sure
    # the model spreads "land there" over "ending at" and "eventually at": one flight
    land = helsinki_service.answer("fly to Porthania and land there")
    assert land["postfix"] == "at_porthania G F" and not land["ambiguous"], land
    assert all(not fly_alike(land["postfix"], a["postfix"], exclusive=True)
               for a in land["alternatives"]), land


def test_a_bare_list_of_places_is_flagged_with_its_other_readings(helsinki_service) -> None:
    said = helsinki_service.answer("Porthania, Kinopalatsi, Ateneum")  # a route? a visit?
    assert said["error"] is None and said["ambiguous"], said
    # whichever it reads, a list of places is where to go, never where not to go
    # (grammar's docstring): the flight over the three in the order said is one of its runs
    route = [set(), {"at_porthania"}, set(), {"at_kinopalatsi"}, set(), {"at_ateneum"}]
    assert ltl.accepts(ltl.parse_postfix(said["postfix"]), route), said
    rival = said["alternatives"][0]
    assert said["score"] - rival["score"] < AMBIGUITY_MARGIN and rival["readback"]
    assert not fly_alike(said["postfix"], rival["postfix"], exclusive=True)
    assert rival["readback"] != said["readback"]
