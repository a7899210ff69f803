"""The general parser (models/general) on maps it was never given: unknown landmarks and
ambiguous instructions answered, a city model kept off maps it does not know, batch parsing and
the pattern evaluation. (How many pattern families it reads from phrasings it never saw is
measured by bench/family_phrasings.py.)"""
from __future__ import annotations

import json
import re

import pytest
import torch

from ltl_parser_node import cli
from ltl_parser_node.interfaces import (AMBIGUITY_MARGIN, GENERAL_MODEL, InstructionService,
                                        Meaning, model_dir_for, rival_gap)
from ltl_parser_node.locations import models_dir
from ltl_parser_node.semantics import equivalent
from ltl_planner_node import ltl
from osm_map_server.environment import load_environment

MODELS_DIR = models_dir()
GENERAL = MODELS_DIR / GENERAL_MODEL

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


def test_an_unknown_landmark_is_named_with_the_closest_ones(service) -> None:
    result = service.answer("Go to the Ateneum, then fly to Kiasma")
    assert result["postfix"] is None
    assert "unknown landmark 'Kiasma'" in result["error"] and "closest:" in result["error"]
    lost = service.answer("fly to the Porthanija library")  # a typo still grounds
    assert lost["error"] is None and "at_porthania" in lost["postfix"]
    cased = service.answer("Go to The Ateneum, then fly to The Kiasma")  # an article, capitalised
    assert "unknown landmark 'Kiasma'" in cased["error"], cased
    assert service.answer("Go to The Ateneum")["error"] is None
    none = service.answer("go to the water tower")
    assert none["error"].startswith("no known landmark mentioned (closest:")


def test_an_ambiguous_instruction_says_so_with_distinct_readings(service) -> None:
    result = service.answer("Ateneum Porthania")
    assert result["error"] is None
    assert result["alternatives"], result
    readings = [result["postfix"]] + [a["postfix"] for a in result["alternatives"]]
    assert all(not equivalent(a, b) for i, a in enumerate(readings) for b in readings[i + 1:])
    assert all(a["readback"] for a in result["alternatives"])
    said = [Meaning(result["postfix"], result["score"])] + \
        [Meaning(a["postfix"], a["score"]) for a in result["alternatives"]]
    assert result["ambiguous"] == (rival_gap(said, exclusive=True) < AMBIGUITY_MARGIN)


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


def test_a_map_model_built_on_the_general_one_starts_from_its_words_and_weights() -> None:
    from ltl_parser_node.model import SemanticParser
    from ltl_parser_node.train_general import fine_tuned
    general = SemanticParser.load(GENERAL)
    tuned = fine_tuned(general, {"environment": "general", "cities": ["helsinki"]})
    assert tuned.vocab.words == general.vocab.words and tuned.vocab.outputs == general.vocab.outputs
    assert tuned.info["built_on"] == general.info["cities"]
    for name, weight in general.network.state_dict().items():
        assert torch.equal(tuned.network.state_dict()[name], weight), name
    assert tuned.network is not general.network
    with pytest.raises(ValueError, match="general parser"):
        fine_tuned(SemanticParser.load(MODELS_DIR / "boston"), {})


def test_pattern_rows_are_written_lifted_and_their_wrong_readings_tabulated(service,
                                                                            tmp_path) -> None:
    from ltl_parser_node.pattern_eval import evaluate_patterns, read_rows, tabulate_shapes
    csv = tmp_path / "rows.csv"  # rows written for this test, in Lang2LTL's columns
    csv.write_text("pattern_type,props,utterance,ltl_formula\n"
                   "visit,\"['a', 'b']\",fly to a and to b whichever you like first,& F a F b\n"
                   "global_avoidance,\"['a']\",never go to a,G ! a\n"
                   "visit,\"['a']\",go to a,G ! a\n", encoding="utf-8")
    result = evaluate_patterns(service, read_rows(csv), keep_rows=True)
    rows = result["rows"]
    assert [r["type"] for r in rows] == ["visit", "global_avoidance", "visit"]
    assert rows[0]["gold"] == "F a & F b" and rows[1]["gold"] == "G !a"
    for row in rows:  # placeholders only: no landmark name, no text of the instruction
        assert set(row) == {"type", "gold", "parse", "equivalent", "on_map"}
        assert set(re.findall(r"[\w?]+", row["parse"] or "")) <= {"a", "b", "?", *"FGXURWM"}, row
    assert any(row["parse"] for row in rows)
    assert rows[2]["equivalent"] is False  # its gold says the opposite of its words
    table = tabulate_shapes(rows)
    assert "visit: 2 rows" in table and "gold  G !a" in table


def test_a_reading_that_ignores_one_constraint_keeps_little_of_the_reward() -> None:
    # "visit Alpha, then Beta, never Beta before Alpha" with the flight b, a, b breaking it: the
    # sequence, which accepts that flight, earns a fifth of the ordered visit's reward
    from ltl_parser_node.annotate import PatternExample
    from ltl_parser_node.patterns import ordered_visit, sequenced_visit
    from ltl_parser_node.train_general import pattern_reward
    a, b = frozenset({"at_a"}), frozenset({"at_b"})
    example = PatternExample("text", "map", "ordered_visit",
                             ltl.to_postfix(ordered_visit(["at_a", "at_b"])),
                             positive=((a, b),), negative=((b, a, b), (a,)))
    named = {"at_a", "at_b"}
    assert pattern_reward(example, example.formula, named) == 1.0
    sequence = ltl.to_postfix(sequenced_visit(["at_a", "at_b"]))
    assert pattern_reward(example, sequence, named) == pytest.approx(0.2)
    assert pattern_reward(example, "at_a G", named) == 0.0  # rejects the satisfying flight


def test_a_finite_visit_rewards_the_visit_not_the_patrol() -> None:
    # "go to Alpha", flown b, a: under LTLf G F a is "a at the last step" and would earn the
    # whole reward; a flight that ends patrols nothing
    from ltl_parser_node.annotate import PatternExample
    from ltl_parser_node.patterns import Lasso
    from ltl_parser_node.train_general import pattern_reward
    a, b = frozenset({"at_a"}), frozenset({"at_b"})
    visit = PatternExample("text", "map", "visit", "at_a F", positive=((b, a),),
                           negative=((b,),))
    assert pattern_reward(visit, "at_a F", {"at_a"}) == 1.0
    assert pattern_reward(visit, "at_a F G", {"at_a"}) == 0.0
    patrol = PatternExample("text", "map", "patrolling", "at_a F G",
                            positive=(Lasso((b,), (a, b)),), negative=(Lasso((a,), (b,)),))
    assert pattern_reward(patrol, "at_a F G", {"at_a"}) == 1.0
    assert pattern_reward(patrol, "at_a F", {"at_a"}) == pytest.approx(0.2)  # a, b, b, ... visits a


def test_a_reading_too_large_to_check_is_rejected_not_a_crash_or_a_hang() -> None:
    # a candidate whose progression grows without end on a long flight (test_ltl's BLOW_UP):
    # the pattern reward and a city reward count it as no run, in bounded time
    from test_ltl import BLOW_UP
    from ltl_parser_node.annotate import PatternExample
    from ltl_parser_node.train_general import pattern_reward
    long_flight = (frozenset(),) * 300 + (frozenset({"at_c"}),)
    example = PatternExample("text", "map", "visit", "at_c F", positive=(long_flight,),
                             negative=((frozenset(),),))
    assert pattern_reward(example, "at_c F", {"at_c"}) == 1.0
    assert pattern_reward(example, BLOW_UP, set()) == 0.0


def test_the_dev_score_counts_a_patrol_of_the_goal_wrong_for_a_flight_that_ends() -> None:
    # "go to X" read as G F x: its plan ends at x, so plain goal accuracy passes it, but the
    # row's flight ends and patrols nothing (ltl.is_run), as the pattern half already judges
    from ltl_parser_node.data import Example, load_city_dir
    from ltl_parser_node.model import Candidate
    from ltl_parser_node.train import CityTask
    from ltl_parser_node.train_general import DevSet
    from ros_graph import shared_data

    city = load_city_dir(shared_data("rss2020-osm", "austin"))
    task = CityTask(city, load_environment(str(city.landmarks_path)))
    goal = task.propositions[7]

    class Reads:
        def __init__(self, postfix: str):
            self.postfix = postfix

        def parse(self, utterance: str) -> list[Candidate]:
            return [Candidate(self.postfix, 0.0)]

    dev = DevSet([task], [[Example("go to it", (0, 7), None, "a")]], [], {})
    visit, patrol = dev.scores(Reads(f"{goal} F"), 8), dev.scores(Reads(f"{goal} F G"), 8)
    assert visit["goal_accuracy"] == visit["planned_goal_accuracy"] == visit["score"] == 1.0
    assert patrol["planned_goal_accuracy"] == 1.0
    assert patrol["goal_accuracy"] == patrol["score"] == patrol["cities"]["austin"] == 0.0
