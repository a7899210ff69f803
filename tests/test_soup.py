"""ltl-average (model soups): the soup of saved parsers is their parameter mean, written as a
model folder that loads and parses; parsers that do not share configuration and vocabulary are
refused; the greedy soup keeps a run only when the dev score does not drop."""
import json

import pytest
import torch

from ltl_planner_node import ltl
from ltl_parser_node import soup
from ltl_parser_node.model import ModelConfig, SemanticParser, Vocabulary

LANDMARKS = {"at_ateneum": ["Ateneum"], "at_porthania": ["Porthania"], "at_kiasma": ["Kiasma"]}
WORDS = "go to then and avoid never visit the".split()


def small_parser(seed: int, landmarks=LANDMARKS, **config) -> SemanticParser:
    torch.manual_seed(seed)
    names = [n for ns in landmarks.values() for n in ns]
    parser = SemanticParser(Vocabulary.build([" ".join(WORDS + names)], landmarks),
                            ModelConfig(**config), info={"environment": "helsinki"})
    with torch.no_grad():
        for p in parser.network.parameters():
            p.normal_(0.0, 1.0)
    return parser


def saved(parser: SemanticParser, directory) -> str:
    parser.save(directory)
    return str(directory)


def test_the_soup_of_two_saved_parsers_is_their_parameter_mean_and_parses(tmp_path) -> None:
    a, b = small_parser(1), small_parser(2)
    out = tmp_path / "soup"
    assert soup.main(["--out", str(out), saved(a, tmp_path / "a"), saved(b, tmp_path / "b")]) == 0
    mixed = SemanticParser.load(out)
    for name, weight in mixed.network.state_dict().items():
        expected = (a.network.state_dict()[name] + b.network.state_dict()[name]) / 2
        assert torch.allclose(weight, expected, atol=1e-6), name
    assert not torch.allclose(mixed.network.state_dict()["word_embedding.weight"],
                              a.network.state_dict()["word_embedding.weight"])
    candidates = mixed.parse("go to the Ateneum then Porthania, never Kiasma")
    assert candidates
    ltl.parse_postfix(candidates[0].postfix)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["averaged"] == [{"run": str(tmp_path / "a"), "weight": 0.5},
                                   {"run": str(tmp_path / "b"), "weight": 0.5}]
    assert mixed.info == {"environment": "helsinki"}


def test_the_soup_says_it_was_trained_on_every_runs_cities() -> None:
    a, b = small_parser(1), small_parser(2)
    a.info.update(cities=["boston", "austin"], pattern_examples=10)
    b.info.update(cities=["helsinki", "boston"], pattern_examples=20)
    assert soup.average([a, b]).info == {"environment": "helsinki",
                                         "cities": ["boston", "austin", "helsinki"]}


def test_weights_are_normalised_and_recorded(tmp_path) -> None:
    a, b = small_parser(1), small_parser(2)
    out = tmp_path / "soup"
    assert soup.main(["--out", str(out), "--weights", "3,1", saved(a, tmp_path / "a"),
                      saved(b, tmp_path / "b")]) == 0
    name = "word_embedding.weight"
    expected = 0.75 * a.network.state_dict()[name] + 0.25 * b.network.state_dict()[name]
    assert torch.allclose(SemanticParser.load(out).network.state_dict()[name], expected,
                          atol=1e-6)
    weights = [r["weight"] for r in json.loads((out / "metrics.json").read_text())["averaged"]]
    assert weights == [0.75, 0.25]


def test_parsers_of_another_vocabulary_or_configuration_are_refused(tmp_path, capsys) -> None:
    a = saved(small_parser(1), tmp_path / "a")
    other_map = dict(LANDMARKS, at_kamppi=["Kamppi"])
    other_vocab = saved(small_parser(2, other_map), tmp_path / "other-vocab")
    assert soup.main(["--out", str(tmp_path / "soup"), a, other_vocab]) == 2
    assert "vocabulary differs" in capsys.readouterr().err
    assert not (tmp_path / "soup").exists()
    other_size = saved(small_parser(3, decoder_hidden=20), tmp_path / "other-size")
    assert soup.main(["--out", str(tmp_path / "soup"), a, other_size]) == 2
    err = capsys.readouterr().err
    assert "configuration differs" in err and "decoder_hidden" in err
    with pytest.raises(ValueError, match="vocabulary differs"):
        soup.average([small_parser(1), small_parser(2, other_map)])
    with pytest.raises(ValueError, match="positive weight"):
        soup.average([small_parser(1), small_parser(2)], [1.0, 0.0])


def test_an_ensemble_folder_is_not_averaged_as_one_run(tmp_path, capsys) -> None:
    a = saved(small_parser(1), tmp_path / "a")
    small_parser(2).save(tmp_path / "a" / "member-1")
    assert soup.main(["--out", str(tmp_path / "soup"), a, a]) == 2
    assert "ensemble" in capsys.readouterr().err


def constant_parser(value: float) -> SemanticParser:
    parser = small_parser(0)
    with torch.no_grad():
        for p in parser.network.parameters():
            p.fill_(value)
    return parser


def test_the_greedy_soup_adds_runs_best_first_while_the_score_does_not_drop() -> None:
    target = 0.6  # the dev score is best when the soup's weights are 0.6

    def score(parser: SemanticParser) -> dict:
        value = float(parser.network.state_dict()["word_embedding.weight"].mean())
        return {"score": -abs(value - target)}

    runs = [("far", constant_parser(5.0)), ("low", constant_parser(0.0)),
            ("best", constant_parser(1.0))]
    kept, log = soup.greedy_soup(runs, score)
    # alone: best -0.4, low -0.6, far -4.4; best+low (0.5) -0.1 is kept, +far (2.0) -1.4 is not
    assert kept == ["best", "low"]
    assert [(e["run"], e["kept"]) for e in log] == [("best", True), ("low", True), ("far", False)]
    assert log[1]["soup"]["score"] == pytest.approx(-0.1)
