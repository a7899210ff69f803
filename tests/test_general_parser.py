"""The general parser (models/general) on maps it was never given: every pattern family read
from phrasings written for these tests, each reading planned on the map, unknown landmarks and
ambiguous instructions answered, a city model kept off maps it does not know, batch parsing and
the pattern evaluation."""
from __future__ import annotations

import json

import pytest

from ltl_parser_node import cli, patterns as P
from ltl_parser_node.evaluate import main as ltl_eval
from ltl_parser_node.interfaces import GENERAL_MODEL, InstructionService, model_dir_for
from ltl_parser_node.locations import models_dir
from ltl_parser_node.semantics import equivalent
from ltl_planner_node import ltl
from ltl_planner_node.planner import plan
from osm_map_server.environment import load_environment

MODELS_DIR = models_dir()
GENERAL = MODELS_DIR / GENERAL_MODEL
ATENEUM, PORTHANIA, KAISA = "at_ateneum", "at_porthania", "at_kaisa_talo"
KINO, THEATRE = "at_kinopalatsi", "at_finnish_national_theatre"

# (instruction, intended formula, whether the planner flies it as a finite mission)
PHRASINGS = [
    ("Could you stop at the Ateneum and at Porthania? Either order works.",
     P.visit([ATENEUM, PORTHANIA]), True),
    ("Make a trip to Kinopalatsi.", P.visit([KINO]), True),
    ("Start by visiting the Ateneum; afterwards head over to Kaisa-talo.",
     P.sequenced_visit([ATENEUM, KAISA]), True),
    ("Go to the Ateneum, then Porthania, then Kaisa-talo, then Kinopalatsi.",
     P.sequenced_visit([ATENEUM, PORTHANIA, KAISA, KINO]), True),
    ("Head to Porthania but never before you have been to the Ateneum.",
     P.ordered_visit([ATENEUM, PORTHANIA]), True),
    ("Visit the Ateneum exactly twice.", P.exactly(ATENEUM, 2), True),
    ("Go to Kinopalatsi at least three times.", P.at_least(KINO, 3), True),
    ("You may go to Porthania, but no more than two times.", P.at_most(PORTHANIA, 2), True),
    ("Whatever you do, stay out of Kaisa-talo.", P.global_avoidance([KAISA]), True),
    ("Don't set foot in Porthania until Kinopalatsi has been visited.",
     P.past_avoidance(PORTHANIA, KINO), True),
    ("Once you have seen the Ateneum, keep away from Porthania for good.",
     P.future_avoidance(ATENEUM, PORTHANIA), True),
    ("Each time you pass the Ateneum, make sure to get to Kaisa-talo later.",
     P.delayed_reaction(ATENEUM, KAISA), True),
    ("Every time you are at Kinopalatsi, go to Porthania straight after.",
     P.prompt_reaction(KINO, PORTHANIA), True),
    ("Stay at the Ateneum until you head to Kinopalatsi.", P.wait(ATENEUM, KINO), True),
    ("Go to Porthania or Kaisa-talo, whichever.", P.choice([PORTHANIA, KAISA]), True),
    ("Fly to Kinopalatsi and land there.", P.end_at(KINO), True),
    ("Keep circling between the Ateneum and Porthania indefinitely.",
     P.patrolling([ATENEUM, PORTHANIA]), False),
    ("From the Ateneum fly to Porthania, then Kaisa-talo, never over Kinopalatsi.",
     ltl.conj(ATENEUM, P.sequenced_visit([PORTHANIA, KAISA]), P.global_avoidance([KINO])), True),
]


@pytest.fixture(scope="module")
def helsinki():
    return load_environment("helsinki")


@pytest.fixture(scope="module")
def service(helsinki) -> InstructionService:
    if not (GENERAL / "config.json").is_file():
        pytest.fail("models/general is missing")
    service = InstructionService.load(GENERAL, helsinki)
    assert service.load_error is None, service.load_error
    return service


def test_an_environment_without_a_model_of_its_own_gets_the_general_one(tmp_path) -> None:
    assert model_dir_for("prc") == GENERAL
    assert model_dir_for("boston") == MODELS_DIR / "boston"
    (tmp_path / "general").mkdir()
    assert model_dir_for("nowhere", tmp_path) == tmp_path / "general"


@pytest.mark.parametrize("text, intended, finite", PHRASINGS, ids=[p[0][:40] for p in PHRASINGS])
def test_each_pattern_family_is_read_and_planned(service, helsinki, text, intended,
                                                 finite) -> None:
    result = service.answer(text)
    assert result["error"] is None, result["error"]
    assert equivalent(result["postfix"], intended), (text, result["infix"],
                                                     ltl.to_infix(intended))
    if finite:  # recurrence is planned as a lasso by the planner: not an LTLf mission
        anchored = text.startswith(("From the Ateneum", "Stay at the Ateneum"))
        start = helsinki.landmark(ATENEUM if anchored else "at_the_lantern_carriers").cell
        path = plan(helsinki.graph, result["postfix"], start)
        cells = [helsinki.graph.nodes[c]["props"] for c in path.cells]
        assert ltl.accepts(intended, cells)


def test_an_unknown_landmark_is_named_with_the_closest_ones(service) -> None:
    result = service.answer("Go to the Ateneum, then fly to Kiasma")
    assert result["postfix"] is None
    assert "unknown landmark 'Kiasma'" in result["error"] and "closest:" in result["error"]
    lost = service.answer("fly to the Porthanija library")  # a typo still grounds
    assert lost["error"] is None and "at_porthania" in lost["postfix"]
    none = service.answer("go to the water tower")
    assert none["error"].startswith("no known landmark mentioned (closest:")


def test_an_ambiguous_instruction_says_so_with_distinct_readings(service) -> None:
    result = service.answer("Ateneum Porthania")
    assert result["error"] is None
    assert result["alternatives"], result
    readings = [result["postfix"]] + [a["postfix"] for a in result["alternatives"]]
    assert all(not equivalent(a, b) for i, a in enumerate(readings) for b in readings[i + 1:])
    assert all(a["readback"] for a in result["alternatives"])
    assert result["ambiguous"] == (result["score"] - result["alternatives"][0]["score"] < 1.0)


def test_a_city_model_never_grounds_another_maps_landmarks() -> None:
    prc = load_environment("prc")
    service = InstructionService.load(MODELS_DIR / "boston", prc)
    answer = service.answer("go to the Commons")
    assert answer["postfix"] is None and "use models/general" in answer["error"]
    general = InstructionService.load(GENERAL, prc).answer("go to the Commons")
    assert general["error"] is None
    assert ltl.propositions(ltl.parse_postfix(general["postfix"])) <= \
        {lm.proposition for lm in prc.landmarks}


def test_batch_parsing_writes_one_json_line_per_instruction(tmp_path, capsys) -> None:
    source = tmp_path / "in.txt"
    source.write_text('go to the Ateneum\n\n{"id": "b", "text": "avoid Porthania, visit '
                      'Kinopalatsi"}\nfly to nowhere\n', encoding="utf-8")
    assert cli.main(["--env", "helsinki", "--file", str(source)]) == 1  # one failed
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["id"] for r in lines][1:] == ["b", "instr-3"]
    assert lines[0]["error"] is None and lines[1]["error"] is None and lines[2]["error"]


def test_pattern_evaluation_scores_meaning_per_type(tmp_path, capsys) -> None:
    rows = tmp_path / "patterns.csv"
    rows.write_text("pattern_type,props,utterance,ltl_formula\n"
                    "visit,\"['a', 'b']\",go to a and b,& F a F b\n"
                    "global_avoidance,\"['a']\",stay away from a,G ! a\n"
                    "global_avoidance,\"['a']\",go to a,G ! a\n", encoding="utf-8")
    out = tmp_path / "out.json"
    assert ltl_eval(["--patterns", str(rows), "--env", "helsinki", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert figures["model"] == str(GENERAL)
    assert figures["types"]["visit"] == {"n": 1, "equivalent": 1, "errors": 0, "accuracy": 1.0}
    assert figures["types"]["global_avoidance"]["equivalent"] == 1  # "go to a" is no avoidance
    assert figures["n"] == 3 and "global_avoidance" in capsys.readouterr().out
