"""The synthetic Helsinki annotator: deterministic, two disjoint template sets, utterances that
name exactly their intent's landmarks, avoid clauses off the trajectory and on the alternative,
and files that the paper-format loader reads unchanged."""
from __future__ import annotations

import dataclasses
import json
import random

import pytest

from ltl_parser_node import annotate as ann
from ltl_parser_node.data import load_city_dir
from ltl_parser_node.interfaces import environment_landmarks, mentioned_landmarks
from ltl_parser_node.text import LandmarkMatcher
from ltl_planner_node import ltl
from osm_map_server.environment import load_environment

N = 40


@pytest.fixture(scope="module")
def env():
    return load_environment("helsinki")


@pytest.fixture(scope="module")
def annotations(env) -> dict[str, list[ann.Annotation]]:
    return {name: ann.annotate(env, N, seed=7, templates=name) for name in ann.TEMPLATES}


def test_same_seed_same_files(env, tmp_path) -> None:
    for out in (tmp_path / "one", tmp_path / "two"):
        ann.write_dataset(env, ann.annotate(env, 15, seed=3, templates="A"), out)
    for name in ("landmarks.json", "train.tsv", "paths.json"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
    other = ann.annotate(env, 15, seed=4, templates="A")
    assert [a.utterances for a in other] != [a.utterances for a in
                                             ann.annotate(env, 15, seed=3, templates="A")]


def phrasings(templates: ann.TemplateSet) -> frozenset[str]:
    """Every phrasing of a template set: each field but its name, the empty phrasing left out."""
    said = [getattr(templates, f.name) for f in dataclasses.fields(templates) if f.name != "name"]
    return frozenset(t for part in said for t in ((part,) if isinstance(part, str) else part)) \
        - {""}


def test_template_sets_are_disjoint(annotations) -> None:
    a, b = (phrasings(ann.TEMPLATES[name]) for name in ("A", "B"))
    assert a and b and not a & b
    utterances = {name: {u for x in annotations[name] for u in x.utterances} for name in "AB"}
    assert not utterances["A"] & utterances["B"]


def test_every_utterance_names_exactly_its_landmarks(env, annotations) -> None:
    matcher = LandmarkMatcher(environment_landmarks(env))
    for name, items in annotations.items():
        assert len(items) == N, f"set {name}: trajectories were dropped"
        for a in items:
            wanted = {ltl.proposition(n) for n in a.intent.landmarks()}
            for utterance in a.utterances:
                assert set(mentioned_landmarks(utterance, matcher)) == wanted, utterance


def test_trajectory_satisfies_its_intent_and_the_alternative_does_not(annotations) -> None:
    items = annotations["A"] + annotations["B"]
    assert sum(bool(a.alt_path) for a in items) > len(items) / 2
    for a in items:
        formula = a.intent.formula()
        assert ltl.accepts(formula, ann.trace(a.path))
        assert a.intent.waypoints[-1] == a.path[-1]
        if a.alt_path:  # the alternative, when there is one, is excluded by the words
            assert not ltl.accepts(formula, ann.trace(a.alt_path))
            assert a.alt_path[-1] == a.path[-1]
            assert a.alt_path[0] == a.path[0] or a.intent.start is not None


def test_avoided_landmark_is_off_the_trajectory_and_on_the_alternative(annotations) -> None:
    avoiding = [a for a in annotations["A"] + annotations["B"] if a.intent.avoid]
    assert len(avoiding) >= 5
    for a in avoiding:
        assert a.intent.avoid not in a.path
        assert a.intent.avoid in a.alt_path


def test_variety_of_phrasings(annotations) -> None:
    said = [u for a in annotations["A"] for u in a.utterances]
    assert any(" after " in u for u in said), "no before/after reversal"
    assert any(u.islower() for u in said), "no lower-cased utterance"
    assert any("Lyhdynkantajat" in u or "yliopisto" in u.lower() for u in said), "no local name"
    assert len(set(said)) > 0.95 * len(said)


def test_files_load_with_the_paper_format_reader(env, annotations, tmp_path) -> None:
    ann.write_dataset(env, annotations["A"], tmp_path)
    city = load_city_dir(tmp_path)
    assert city.malformed == 0
    assert len(city.examples) == sum(len(a.utterances) for a in annotations["A"])
    assert sum(ex.alt_trajectory is not None for ex in city.examples) == sum(
        len(a.utterances) for a in annotations["A"] if a.alt_path)
    payload = json.loads((tmp_path / "landmarks.json").read_text())
    assert payload["env"] == "helsinki"
    assert [lm["id"] for lm in payload["landmarks"]] == list(range(len(env.landmarks)))
    assert [lm["name"] for lm in payload["landmarks"]] == [lm.name for lm in env.landmarks]
    first = city.examples[0]
    assert city.landmark_names(first.trajectory) == list(annotations["A"][0].path)


def test_typo_is_one_small_slip() -> None:
    rng = random.Random(0)
    for _ in range(50):
        slipped = ann.typo(rng, "Kinopalatsi Porthania")
        assert slipped != "Kinopalatsi Porthania"
        assert abs(len(slipped) - len("Kinopalatsi Porthania")) <= 1
    assert ann.typo(rng, "Ode to Art") == "Ode to Art"  # no word long enough to misspell


def test_spoken_names_strip_parentheses_and_split_aliases() -> None:
    names = ann.spoken_names("The Curtain (Memorial to Ida Aalberg)",
                             ("Esirippu / Ida Aalbergin muistomerkki",))
    assert names[0] == "The Curtain"
    assert {"Memorial to Ida Aalberg", "Esirippu", "Ida Aalbergin muistomerkki"} <= set(names)


def test_command_line(tmp_path, capsys) -> None:
    out = tmp_path / "synth"
    assert ann.main(["--env", "helsinki", "--n", "5", "--seed", "1", "--templates", "B",
                     "--out", str(out)]) == 0
    assert "template set B" in capsys.readouterr().out
    assert load_city_dir(out).examples
    assert ann.main(["--env", "atlantis", "--n", "5", "--out", str(tmp_path / "x")]) == 2
    assert "atlantis" in capsys.readouterr().err


def test_with_the_alt_signal_a_reading_that_keeps_no_avoidance_earns_nothing(env, tmp_path) -> None:
    # "go to X but never over Y" read F (x & F !y) fits the trajectory, the planner and every
    # named landmark; only the alternative path (it crosses Y) rejects it (ltl-train-general --alt)
    from ltl_parser_node.train import DEFAULT_SIGNALS, CityTask, Rewarder
    ann.write_dataset(env, ann.annotate(env, 40, seed=5, templates="A"), tmp_path)
    task = CityTask(load_city_dir(tmp_path), load_environment(str(tmp_path / "landmarks.json")))
    plain, with_alt = Rewarder(task, DEFAULT_SIGNALS), Rewarder(task, DEFAULT_SIGNALS + ("alt",))
    annotations = ann.annotate(env, 40, seed=5, templates="A")
    checked = 0
    for i, example in enumerate(task.data.examples):
        a = next(a for a in annotations if example.utterance in a.utterances)
        if a.intent.avoid is None or a.intent.start is not None or not example.alt_trajectory:
            continue
        goal, avoided = (ltl.proposition(n) for n in (a.intent.waypoints[-1], a.intent.avoid))
        if len(a.intent.waypoints) > 1:
            continue
        mentioned = {goal, avoided}
        degenerate, meant = f"{goal} {avoided} ! F & F", f"{goal} F {avoided} ! G &"
        assert plain(i, example, degenerate, mentioned) > 0  # the signals it slipped through
        assert with_alt(i, example, degenerate, mentioned) == 0
        assert with_alt(i, example, meant, mentioned) > 0
        checked += 1
    assert checked > 0
