"""The parser's instruction handling and /ltl/result JSON (shared by node and CLI), and the
ltl-parse command line, with a real tiny seq2seq model."""
from __future__ import annotations

import json

import pytest

from ltl_parser_node import cli, interfaces, semantics
from ltl_parser_node.interfaces import (InstructionError, InstructionService, check_result,
                                        check_text, environment_landmarks, error_result,
                                        distinct_readings, read_instruction, result_from_json,
                                        result_to_json)
from ltl_parser_node.model import Candidate
from ltl_parser_node.patterns import readback
from ltl_parser_node.semantics import MONA_AVAILABLE
from ltl_planner_node import ltl
from osm_map_server.environment import load_environment
from ros_graph import ROOT
from test_parser_node import build_tiny_model


@pytest.fixture(scope="module")
def env():
    return load_environment("helsinki")


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    return build_tiny_model(tmp_path_factory.mktemp("tiny-model"))


@pytest.fixture(scope="module")
def service(model_dir, env) -> InstructionService:
    return InstructionService.load(model_dir, env, beam=4)


def test_plain_text_and_json_envelopes() -> None:
    plain = read_instruction("go to Porthania", "instr-1")
    assert (plain.id, plain.text) == ("instr-1", "go to Porthania")
    framed = read_instruction('{"id": "a7", "text": "go to Porthania"}', "instr-2")
    assert (framed.id, framed.text) == ("a7", "go to Porthania")
    assert read_instruction('{"text": "go to Porthania"}', "instr-3").id == "instr-3"
    assert read_instruction('"go to Porthania"', "instr-4").text == '"go to Porthania"'
    for raw in ('{"id": "x"}', '{"id": "x", "text": 4}', '{"id": [1], "text": "go"}'):
        with pytest.raises(InstructionError):
            read_instruction(raw, "instr-5")


@pytest.mark.parametrize("text, reason", [
    ("", "empty"), (" \n ", "empty"), ("a" * 1001, "too long"),
    ("go\x00 to Porthania", "control"), ("go to \u200bPorthania", "control"),
])
def test_bad_text_is_refused(text, reason) -> None:
    with pytest.raises(InstructionError, match=reason):
        check_text(text)


def test_text_at_the_limit_is_accepted() -> None:
    assert check_text("  go to Porthania " + "x" * 982).startswith("go to Porthania")


def test_a_parse_result(service, env) -> None:
    result = service.answer('{"id": "r1", "text": "From the Ateneum go to Porthania"}')
    assert result["id"] == "r1" and result["error"] is None
    formula = ltl.parse_postfix(result["postfix"])
    assert result["readback"] == readback(formula, env.names)
    assert result["landmarks"] == sorted(env.names[p] for p in ltl.propositions(formula))
    assert result_from_json(result_to_json(result)) == result


@pytest.mark.parametrize("text", ["Helsingin yliopisto", "the porthannia", "KAISA-TALO",
                                  "the lantern carriers", "Lyhdynkantajat"])
def test_landmarks_in_other_names_cases_and_typos_are_known(service, text) -> None:
    assert service.answer(f"fly to {text}")["error"] is None


def test_unknown_landmarks_are_refused_with_the_known_ones(service) -> None:
    result = service.answer("fly to the moon")
    assert "no known landmark" in result["error"] and "Porthania" in result["error"]


def test_plain_instructions_get_sequential_ids(model_dir, env) -> None:
    fresh = InstructionService.load(model_dir, env)
    assert [fresh.answer("go to Porthania")["id"] for _ in range(2)] == ["instr-1", "instr-2"]
    assert fresh.answer("")["id"] == "instr-3"


def test_a_model_that_does_not_load_is_every_answer(tmp_path, env) -> None:
    (tmp_path / "config.json").write_text('{"kind": "seq2seq"}')
    broken = InstructionService.load(tmp_path, env)
    result = broken.answer('{"id": "z", "text": "go to Porthania"}')
    assert result["id"] == "z" and "failed to load" in result["error"]


def test_result_validation() -> None:
    good = error_result("e1", "go", "no model")
    assert check_result(good) is good
    for broken in ({**good, "error": None}, {**good, "nbest": [{"postfix": "at_a"}]},
                   {k: v for k, v in good.items() if k != "readback"}, [good]):
        with pytest.raises(ValueError):
            check_result(broken)
    with pytest.raises(ValueError, match="not JSON"):
        result_from_json("{")


def test_command_line(model_dir, capsys) -> None:
    assert cli.main(["--model", str(model_dir), "--env", "helsinki", "--beam", "3",
                     "From Ateneum go to Porthania"]) == 0
    out = capsys.readouterr().out
    assert "postfix:" in out and "infix:" in out and "read-back:" in out and " 1. " in out
    assert " 4. " not in out  # at most the beam's 3, fewer when spellings merge
    assert cli.main(["--model", str(model_dir), "--json", "go to Porthania"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["error"] is None and ltl.parse_postfix(payload["postfix"])


@pytest.mark.parametrize("argv, reason", [
    (["   "], "empty"), (["fly to the moon"], "no known landmark"),
    (["--env", "atlantis", "go to Porthania"], "atlantis"),
])
def test_command_line_refuses_bad_input(model_dir, capsys, argv, reason) -> None:
    assert cli.main(["--model", str(model_dir), *argv]) == 1
    assert reason in capsys.readouterr().err


def test_command_line_without_a_model(tmp_path, capsys) -> None:
    assert cli.main(["--model", str(tmp_path / "none"), "go to Porthania"]) == 1
    assert "failed to load" in capsys.readouterr().err


def test_environment_names_include_aliases(env) -> None:
    table = environment_landmarks(env)
    assert "Helsingin yliopisto" in table["at_university_of_helsinki"]


def test_mentions_reach_the_parser_under_its_names(service) -> None:
    from ltl_parser_node.interfaces import canonical_mentions
    text = canonical_mentions("Fly to Helsingin yliopisto, then the curtain; avoid Porthannia!",
                              service.matcher, {"at_university_of_helsinki": "University of "
                                                "Helsinki", "at_porthania": "Porthania"})
    assert text == "fly to University of Helsinki then the curtain avoid Porthania"


def test_the_committed_helsinki_model_grounds_local_names(env) -> None:
    trained = InstructionService.load(ROOT / "models" / "helsinki", env)
    result = trained.answer("Fly to the Kansalliskirjasto please")
    assert result["error"] is None and result["landmarks"] == ["The National Library of Finland"]


def test_a_dry_run_is_answered_and_the_planner_takes_no_task_from_it(service) -> None:
    from ltl_planner_node.interfaces import parsed_task
    dry = service.answer('{"id": "d", "text": "go to the Ateneum", "dry_run": true}')
    assert dry["error"] is None and dry["dry_run"] is True
    assert parsed_task(result_to_json(dry)) == ("d", None)
    real = service.answer('{"id": "d", "text": "go to the Ateneum"}')
    assert parsed_task(result_to_json(real)) == ("d", real["postfix"])
    with_bad_flag = service.answer('{"id": "e", "text": "go to the Ateneum", "dry_run": "yes"}')
    assert with_bad_flag["error"] == 'instruction JSON "dry_run" must be true or false'


SAID_ONCE, SAID_TWICE = "at_x F at_y G ! &", "at_x F at_y G ! & F at_y G ! &"
"""The same task spelled twice: no trace tells them apart, the progressions or MONA must."""


@pytest.mark.skipif(not MONA_AVAILABLE, reason="needs MONA (Debian package 'mona')")
def test_readings_mona_has_no_time_for_count_as_two_meanings(monkeypatch) -> None:
    spellings = [Candidate(SAID_ONCE, -1.0), Candidate(SAID_TWICE, -1.2)]
    assert [r.postfix for r in distinct_readings(spellings)] == [SAID_ONCE]
    monkeypatch.setattr(interfaces, "READINGS_BUDGET_S", 0.0)
    assert [r.postfix for r in distinct_readings(spellings)] == [SAID_ONCE]  # no MONA needed
    monkeypatch.setattr(semantics, "progression_equivalent", lambda f, g, **_: None)  # undecided
    assert [r.postfix for r in distinct_readings(spellings)] == [SAID_ONCE, SAID_TWICE]


@pytest.mark.skipif(not MONA_AVAILABLE, reason="needs MONA (Debian package 'mona')")
def test_the_best_reading_is_shown_in_the_shortest_spelling_of_its_meaning() -> None:
    # the likelier spelling repeats itself; a less likely one says the same in fewer tokens
    candidates = [Candidate(SAID_TWICE, -1.0), Candidate("at_z F", -1.5),
                  Candidate(SAID_ONCE, -2.0)]
    assert distinct_readings(candidates) == [interfaces.Meaning(SAID_ONCE, -1.0),
                                             interfaces.Meaning("at_z F", -1.5)]
    names = {"at_x": "X", "at_y": "Y", "at_z": "Z"}
    result = interfaces.parse_result("r", "go to X, never Y", candidates, names)
    assert result["postfix"] == SAID_ONCE and result["score"] == -1.0
    assert result["readback"] == readback(ltl.parse_postfix(SAID_ONCE), names) == (
        "go to X and not (always at Y)")
    assert result["alternatives"][0]["readback"] == "go to Z"
    assert result["nbest"][0]["postfix"] == SAID_TWICE
