"""SAIL: the map readers and pose graph on the real XML, the .settrc reader on the real files, a
plan of "go forward to the hatrack" on the real grid map, the benchmark's scoring, and clear
errors for bad maps and truncated instruction files."""
from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import networkx as nx
import pytest
import torch

from ltl_planner_node import ltl
from ltl_planner_node.planner import plan
from ltl_parser_node import evaluate, sail, train
from ltl_parser_node.model import Ensemble, ModelConfig, SemanticParser, Vocabulary, meaning, \
    member_dirs
from ltl_parser_node.sail_data import MAP_NAMES, Instruction, load_map_data, read_settrc
from osm_map_server import cli
from osm_map_server.environment import MapError, load_environment
from osm_map_server.sail import Pose, pose_propositions, read_sail_map, relative_propositions
from ros_graph import shared_data

ROOT = Path(__file__).resolve().parents[1]
# (intersections, hall segments, items, numbered positions) as the three files hold them
COUNTS = {"grid": (28, 40, 11, 7), "jelly": (38, 41, 11, 7), "l": (34, 40, 11, 7)}
# (paragraphs, sentences, malformed blocks) of the three .settrc files
SETTRC = {"grid": (224, 874, 0), "jelly": (240, 1282, 1), "l": (236, 1070, 0)}


@pytest.fixture(scope="module")
def sail_dir() -> Path:
    return shared_data("sail")


@pytest.fixture(scope="module")
def grid():
    return load_environment("sail-grid") if shared_data("sail", "map-grid.xml") else None


@pytest.mark.parametrize("name", MAP_NAMES)
def test_maps_read_into_pose_graphs(sail_dir, name):
    nodes, halls, items, positions = COUNTS[name]
    env = load_environment(f"sail-{name}")
    assert (len(env.sail.items), len(env.sail.halls), len(env.landmarks),
            len(env.sail.positions)) == (nodes, halls, items, positions)
    graph = env.graph
    assert graph.is_directed() and graph.number_of_nodes() == 4 * nodes
    # two turns from every pose, and FORWARD both ways along every hall
    assert graph.number_of_edges() == 2 * 4 * nodes + 2 * halls
    assert nx.is_strongly_connected(graph)
    assert {a for _, _, a in graph.edges(data="action")} == {"FORWARD", "LEFT", "RIGHT"}
    assert env.sail.objects == ["barstool", "chair", "easel", "hatrack", "lamp", "sofa"]
    assert len(env.sail.floors) == 8 and env.sail.walls == ["butterfly", "fish", "tower"]


def test_a_pose_sees_its_intersection_and_the_hall_ahead(grid):
    """Grid position 1 is (1, 6), with the easel; heading 0 faces the brick hall north, with
    fish on its walls and the hatrack at its end; the flower hall crosses there."""
    sail_map = grid.sail
    assert grid.sail.positions[1] == (1, 6)
    seen = pose_propositions(sail_map, Pose(1, 6, 0))
    assert {"at_object_easel", "at_facing_brick", "at_facing_fish", "at_sees_hatrack",
            "at_floor_brick", "at_floor_flower", "at_intersection"} <= seen
    assert "at_hall_end" not in seen
    assert "at_hall_end" in pose_propositions(sail_map, Pose(1, 5, 0))  # the hall ends there
    assert "at_dead_end" in pose_propositions(sail_map, Pose(4, 7, 0))
    start = Pose(1, 8, 0)
    assert relative_propositions(sail_map, start, Pose(1, 6, 0)) == {"at_heading_same",
                                                                     "at_steps_2"}
    assert relative_propositions(sail_map, start, Pose(1, 8, 270)) == {"at_heading_left"}
    assert relative_propositions(sail_map, start, Pose(0, 8, 270)) == {"at_heading_left",
                                                                       "at_steps_1"}
    props = grid.propositions
    assert len(props) == len(set(props)) and all(ltl.is_proposition(p) for p in props)


def test_go_forward_to_the_hatrack_plans_a_pose_sequence(grid):
    """From position 1 facing north the hatrack is one segment straight ahead; facing south the
    plan turns around first (two quarter turns), then walks that segment."""
    for heading, turns in ((0, 0), (180, 2)):
        start = Pose(1, 6, heading)
        found = plan(grid.graph_from(start), "at_object_hatrack F", grid.pose_id(start))
        poses = grid.poses_of(found.cells)
        assert poses[0] == start and poses[-1] == Pose(1, 5, 0)
        assert len(poses) == 2 + turns and found.cost == 1.0 + 0.5 * turns
        assert found.landmarks == ["easel", "hatrack"]
        assert all(b in grid.graph[a] for a, b in zip(found.cells, found.cells[1:]))


def test_the_parser_reads_go_forward_to_the_hatrack_on_a_map_it_never_saw(grid):
    """models/sail-grid was trained on the jelly and L maps only."""
    model = ROOT / "models" / "sail-grid"
    if not (model / "config.json").is_file():
        pytest.fail("models/sail-grid is missing: train it with ltl-train --sail")
    parser = SemanticParser.load(model)
    walker = sail.Walker(grid)
    postfix, poses, error = sail.Follower(parser, walker).sentence(
        Pose(1, 6, 0), "go forward to the hatrack", sail.SENTENCE_BY_SENTENCE)
    assert error is None and "at_object_hatrack" in postfix
    assert poses[-1].node == (1, 5)


def test_the_weak_reward_of_go_forward_to_the_hatrack(grid):
    """No label: a formula earns reward when the follower's start-relative trace satisfies it,
    its plan ends at the follower's end pose and it names only items the sentence names."""
    ins = Instruction("go forward to the hatrack", (Pose(1, 6, 0), Pose(1, 5, 0)), ("FORWARD",))
    walker = sail.Walker(grid)
    labels = walker.labels(ins)
    assert "at_heading_same" in labels[0] and "at_object_easel" in labels[0]
    assert {"at_object_hatrack", "at_heading_same", "at_steps_1"} <= labels[1]
    assert "at_object_hatrack F" in sail.proposals(ins, labels, max_tokens=24)
    rewarder = sail.SailRewarder({"grid": walker}, frozenset({"at_object_hatrack",
                                                              "at_object_sofa"}))
    example = sail.SailExample(ins.text, "grid", ins)
    named = {"at_object_hatrack"}
    assert rewarder(0, example, "at_object_hatrack F", named) == 1.0
    assert rewarder(0, example, "at_steps_1 F", named) == 1.0
    assert 0.0 < rewarder(0, example, "at_steps_1 at_steps_1 & F", named) < 1.0  # not simplest
    assert rewarder(1, example, "at_object_hatrack F", set()) == 0.0  # an item not named
    assert rewarder(0, example, "at_object_sofa F", {"at_object_sofa"}) == 0.0  # elsewhere
    assert rewarder(0, example, "at_heading_left F", named) == 0.0  # the follower never turned


def rotation(env) -> sail.Renaming:
    """The renaming that gives every floor, wall picture and item the next name of its kind:
    nothing keeps its name."""
    kinds = {"floor": env.sail.floors, "wall": env.sail.walls, "item": env.sail.objects}
    return sail.Renaming({kind: dict(zip(names, names[1:] + names[:1]))
                          for kind, names in kinds.items()})


def test_a_renaming_renames_a_sentence_and_its_map_alike(grid):
    """A consistent renaming: the sentence's words for floors, wall pictures and items and the
    map's propositions are permuted alike. On the renamed copy of the real grid map (halls and
    items renamed) every pose sees what it saw, renamed, so the follower's trace satisfies the
    renamed formula and the renamed sentence names the renamed items."""
    renaming = rotation(grid)  # brick -> concrete, hatrack -> lamp, tower -> butterfly, ...
    text = "go forward along the red brick hall to the hat rack, past the eiffel tower pictures"
    assert renaming.sentence(text) == \
        "go forward along the concrete hall to the lamp past the butterfly pictures"
    assert renaming.sentence("walk past the chairs on the blue floor") == \
        "walk past the easel on the brick floor"
    assert renaming.sentence("go past the stool to the coat rack") == \
        "go past the chair to the lamp"  # every name the landmark reader takes
    assert renaming.sentence("face the aesal") is None  # not a name the landmark reader takes
    assert renaming.sentence("follow the stone hall") is None  # gravel or concrete
    item, floor, wall = (renaming.names[k] for k in ("item", "floor", "wall"))
    renamed_map = replace(grid.sail, items={n: item.get(i, i) for n, i in grid.sail.items.items()},
                          halls={k: replace(h, floor=floor[h.floor], wall=wall[h.wall])
                                 for k, h in grid.sail.halls.items()})
    for pose in grid.poses:
        assert pose_propositions(renamed_map, pose) == {
            renaming.propositions.get(p, p) for p in pose_propositions(grid.sail, pose)}
    ins = Instruction("go forward to the hatrack", (Pose(1, 6, 0), Pose(1, 5, 0)), ("FORWARD",))
    trace = [{renaming.propositions.get(p, p) for p in props}
             for props in sail.Walker(grid).labels(ins)]
    assert ltl.accepts(ltl.parse_postfix("at_object_lamp F"), trace)
    assert "at_object_hatrack" in trace[0]  # the easel the walk starts at, renamed
    assert not ltl.accepts(ltl.parse_postfix("at_object_hatrack at_steps_1 & F"), trace)
    assert renaming.formula("at_object_hatrack at_facing_brick & F") == \
        "at_object_lamp at_facing_concrete & F"
    assert renaming.inverse.formula("at_object_lamp at_facing_concrete & F") == \
        "at_object_hatrack at_facing_brick & F"


def test_training_reads_renamed_copies_rewarded_as_the_example(grid):
    """With `TrainConfig.rename` the network reads the sentence renamed and writes the renamed
    map's propositions; the reward is the example's own, of the formula renamed back. Off
    (the default), training reads the example itself."""
    ins = Instruction("go forward to the hatrack", (Pose(1, 6, 0), Pose(1, 5, 0)), ("FORWARD",))
    example = sail.SailExample(ins.text, "grid", ins)
    walkers = {"grid": sail.Walker(grid)}
    plain = sail.SailTrainer(walkers, [example], [], replace(sail.SAIL_TRAINING, epochs=1))
    assert plain.config.rename == 0.0 and plain.view(0)[0] is plain.inputs[0]
    trainer = sail.SailTrainer(walkers, [example], [],
                               replace(sail.SAIL_TRAINING, epochs=1, rename=1.0))
    renamed = set()
    for _ in range(20):
        inp, to_view, from_view = trainer.view(0)
        item = to_view("at_object_hatrack")
        assert inp.text.mentioned == [item] and from_view(item) == "at_object_hatrack"
        assert trainer.reward(0, from_view(f"{item} F")) == 1.0
        renamed.add(item)
    assert len(renamed) > 2  # random permutations, not one fixed renaming
    loss, _, rewarded = trainer.example_loss(0)
    assert rewarded and loss is not None and torch.isfinite(loss)



@pytest.mark.parametrize("argv", [["--landmarks", "l.json", "--tsv", "t.tsv", "--rename", "0.5"],
                                  ["--sail", "sail", "--test-map", "grid", "--rename", "1.5"]])
def test_ltl_train_takes_rename_as_a_share_for_sail_only(argv, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        train.main([*argv, "--out", str(tmp_path / "out")])
    assert exit_.value.code == 2 and "--rename takes a share from 0 to 1" in capsys.readouterr().err

def test_an_item_is_read_by_the_names_people_give_it(sail_dir, grid):
    """The route writers say "stool", never "barstool": read by its map name alone, the barstool
    was never mentioned, so training never rewarded a formula naming it and execution skipped
    every one that did. On the real grid sentence both now take it."""
    ins = next(i for i in load_map_data(sail_dir, "grid")[1].instructions
               if i.text == "turn left at the stool")
    walker = sail.Walker(grid)
    trainer = sail.SailTrainer({"grid": walker}, [sail.SailExample(ins.text, "grid", ins)], [],
                               replace(sail.SAIL_TRAINING, epochs=1))
    assert trainer.mentioned[0] == {"at_object_barstool"}
    assert trainer.reward(0, "at_object_barstool at_heading_left & F") > 0.0
    parser = NBestParser({ins.text: [("at_object_barstool at_heading_left & F", -0.1),
                                     ("at_heading_left F", -0.2)]},
                         mentioned=trainer.parser.mentions(ins.text))
    parser.vocab = trainer.parser.vocab
    kept = sail.Follower(parser, walker).candidates(ins.text)[0]
    assert kept[0].postfix == "at_object_barstool at_heading_left & F"
    names = trainer.parser.vocab.landmarks
    assert {"stool", "bar stool", "barstools"} <= set(names["at_object_barstool"])
    assert {"couch", "bench", "benches"} <= set(names["at_object_sofa"])
    assert {"coat rack", "coatrack", "hat rack"} <= set(names["at_object_hatrack"])
    assert trainer.parser.mentions("walk past the benches to the coat rack") == \
        ["at_object_sofa", "at_object_hatrack"]
    assert trainer.parser.mentions("face the aesal") == []  # a misspelling is no name


def test_a_sentence_executes_the_best_reading_that_names_only_what_it_names(grid):
    """"turn around to face the hatrack": seeing the sofa down the hall names the sofa, which
    the sentence does not; the next reading, seeing the hatrack, is executed."""
    named = frozenset({"at_object_hatrack", "at_object_sofa", "at_position_1"})
    assert sail.unnamed({"at_sees_sofa", "at_floor_blue"}, named, set()) == {"at_object_sofa"}
    assert sail.unnamed({"at_sees_sofa", "at_position_1"}, named, {"at_object_sofa"}) == \
        {"at_position_1"}
    assert sail.unnamed({"at_sees_lamp", "at_object_hatrack"}, named,
                        {"at_object_hatrack"}) == set()  # the lamp has no name here

    text = "turn around to face the hatrack"
    parser = NBestParser({text: [("at_sees_sofa F", -0.1), ("at_sees_hatrack F", -0.2)]},
                         mentioned=["at_object_hatrack"])
    start = Pose(1, 6, 180)
    postfix, poses, error = sail.Follower(parser, sail.Walker(grid)).sentence(
        start, text, sail.SENTENCE_BY_SENTENCE)
    assert (postfix, error) == ("at_sees_hatrack F", None)
    assert poses[0] == start and poses[-1] == Pose(1, 6, 0)  # two turns, no step


def test_a_formula_naming_a_floor_or_step_count_the_sentence_does_not_say_is_skipped(grid):
    """"turn right" read as facing the wood floor (what stood there on a training map) and "go
    to the end of the hall" read as two steps: with the kind checked, the next reading is
    executed; unchecked (the old rule), the first."""
    walker, start = sail.Walker(grid), Pose(1, 6, 180)
    floors, steps = (replace(sail.SENTENCE_BY_SENTENCE, unnamed_kinds=(kind,))
                     for kind in sail.NAMING_KINDS)
    for text, misread, read, checked in [
            ("turn right", "at_facing_wood F", "at_heading_right F", floors),
            ("go to the end of the hall", "at_steps_2 F", "at_hall_end F", steps)]:
        parser = NBestParser({text: [(misread, -0.1), (read, -0.2)]})
        follower = sail.Follower(parser, walker)
        assert follower.sentence(start, text, checked)[0] == read
        assert follower.sentence(start, text, sail.SENTENCE_BY_SENTENCE)[0] == misread
    assert sail.said("walk two blocks down the stone hall to the fish", sail.NAMING_KINDS) == {
        "at_steps_2", "at_floor_gravel", "at_facing_gravel", "at_floor_concrete",
        "at_facing_concrete", "at_wall_fish", "at_facing_fish"}
    assert sail.said("go forward a segment, then once more", ("steps",)) == {"at_steps_1"}
    assert sail.said("take the third right", ("steps",)) == {"at_steps_3"}
    assert sail.said("go to the next intersection", sail.NAMING_KINDS) == set()
    with pytest.raises(ValueError, match="unnamed_kinds"):
        replace(sail.SENTENCE_BY_SENTENCE, unnamed_kinds=("items",))


class NBestParser:
    """A parser double: each sentence's n-best (postfix, log-probability), best first, and the
    landmarks a sentence names."""

    vocab = SimpleNamespace(landmarks={"at_object_hatrack": ["hatrack"], "at_object_sofa": ["sofa"],
                                       "at_object_lamp": ["lamp"], "at_sees_sofa": []})

    def __init__(self, nbest: dict[str, list[tuple[str, float]]], mentioned=()):
        self.nbest, self.mentioned = nbest, list(mentioned)

    def parse(self, text):
        return [SimpleNamespace(postfix=p, score=score) for p, score in self.nbest[text]]

    def mentions(self, text):
        return self.mentioned


# At the hatrack (1, 5) facing east, "turn" is read left (north, into the wall: the hall ends
# there) before right (south, down the hall to the easel at (1, 6)).
AT_HATRACK_FACING_EAST = Pose(1, 5, 90)


def turn(right: float) -> tuple[str, list[tuple[str, float]]]:
    return "turn", [("at_heading_left F", -0.4), ("at_heading_right F", right)]


def test_a_paragraph_read_whole_drops_a_reading_that_strands_the_next_sentence(grid):
    """"turn. walk one segment forward": the top reading of the turn faces the wall, where the
    walk (one segment, never turning) has no plan; sentence by sentence the walk is skipped and
    the paragraph ends at the hatrack; read whole, the turn is read the other way and the walk
    reaches the easel. A beam of one pose is still greedy and strands too."""
    walk = ("walk one segment forward", [("at_steps_1 F at_heading_same G &", -0.1)])
    follower = sail.Follower(NBestParser(dict([turn(-0.9), walk])), sail.Walker(grid))
    texts = ["turn", walk[0]]
    assert follower.readings(Pose(1, 5, 0), walk[0], sail.SENTENCE_BY_SENTENCE) == []
    assert follower.paragraph(AT_HATRACK_FACING_EAST, texts, sail.SENTENCE_BY_SENTENCE) == \
        Pose(1, 5, 0)
    greedy = sail.Execution(formulas=2, ends=1, beam=1, cost_weight=0.0)
    assert follower.paragraph(AT_HATRACK_FACING_EAST, texts, greedy) == Pose(1, 5, 0)
    whole = sail.Execution(formulas=2, ends=1, beam=4, cost_weight=0.0)
    assert follower.paragraph(AT_HATRACK_FACING_EAST, texts, whole) == Pose(1, 6, 180)
    only_top = sail.Execution(formulas=1, ends=1, beam=4, cost_weight=0.0)
    assert follower.paragraph(AT_HATRACK_FACING_EAST, texts, only_top) == Pose(1, 5, 0)


def test_a_paragraph_read_whole_weighs_the_detour_a_reading_costs_the_next_sentence(grid):
    """"turn. walk one segment": facing the wall the walk turns first (half a segment more) and
    goes along the grass hall; facing south it walks straight to the easel. Without a cost
    weight the likelier turn wins; at one log-probability unit per segment the half segment
    outweighs the turn's 0.3 of log-probability: -0.4 - 0.5 - 1.5 < -0.7 - 0.5 - 1.0."""
    walk = ("walk one segment", [("at_steps_1 F", -0.1)])
    follower = sail.Follower(NBestParser(dict([turn(-0.7), walk])), sail.Walker(grid))
    texts = ["turn", walk[0]]
    free = sail.Execution(formulas=2, ends=1, beam=4, cost_weight=0.0)
    weighed = sail.Execution(formulas=2, ends=1, beam=4, cost_weight=1.0)
    [facing_wall] = follower.readings(Pose(1, 5, 0), walk[0], weighed)
    assert facing_wall.cost == 1.5 and facing_wall.poses[-1].node in {(0, 5), (2, 5)}
    assert follower.paragraph(AT_HATRACK_FACING_EAST, texts, free) == facing_wall.poses[-1]
    assert follower.paragraph(AT_HATRACK_FACING_EAST, texts, weighed) == Pose(1, 6, 180)
    assert follower.sentence(AT_HATRACK_FACING_EAST, "turn", weighed)[1][-1] == Pose(1, 5, 0)


def test_a_paragraph_may_read_its_start_heading_from_its_sentences(grid):
    """"turn left. walk straight on to the lamp", given at the hatrack facing the wall (north):
    from that heading the left turn faces west, where no straight walk reaches the lamp (south),
    so the walk is skipped; with the start heading read from the sentences, the start facing
    west makes the left turn face south and the walk reaches the lamp."""
    nbest = {"turn left": [("at_heading_left F", -0.1)],
             "walk straight on to the lamp": [("at_object_lamp F at_heading_same G &", -0.1)]}
    follower = sail.Follower(NBestParser(nbest, mentioned=["at_object_lamp"]), sail.Walker(grid))
    given = sail.Execution(formulas=1, ends=1, beam=4, cost_weight=0.0)
    read = sail.Execution(formulas=1, ends=1, beam=4, cost_weight=0.0, read_start_heading=True)
    assert follower.paragraph(Pose(1, 5, 0), list(nbest), given) == Pose(1, 5, 270)
    assert follower.paragraph(Pose(1, 5, 0), list(nbest), read) == Pose(1, 7, 180)


def test_consensus_executes_the_end_most_of_the_n_best_reaches(grid):
    """"go to the lamp" from the easel facing north: the top formula walks to the hall's end at
    the hatrack (1, 5); the next two go to the lamp (1, 7), one facing south, one west. Their
    mass, e^-0.8 + e^-0.9, outweighs the top's e^-0.5, so by end intersection the lamp wins and
    its best reading is executed; by end pose each lamp pose alone has less than the hatrack;
    at temperature 0.25 the top formula's lead is sharper than their sum; without consensus
    the top formula is executed. A paragraph of the one sentence ends alike."""
    text = "go to the lamp"
    nbest = [("at_hall_end F", -0.5), ("at_object_lamp F", -0.8),
             ("at_object_lamp at_heading_left & F", -0.9)]
    follower = sail.Follower(NBestParser({text: nbest}, mentioned=["at_object_lamp"]),
                             sail.Walker(grid))
    start, hatrack, lamp = Pose(1, 6, 0), Pose(1, 5, 0), Pose(1, 7, 180)
    top = sail.Execution(formulas=3, ends=1, beam=4, cost_weight=0.0)
    by_intersection = replace(top, consensus="intersection")
    assert [r.poses[-1] for r in follower.readings(start, text, top)] == \
        [hatrack, lamp, Pose(1, 7, 270)]
    assert follower.sentence(start, text, top)[:2] == ("at_hall_end F", [start, hatrack])
    postfix, poses, error = follower.sentence(start, text, by_intersection)
    assert (postfix, poses[-1], error) == ("at_object_lamp F", lamp, None)
    assert follower.sentence(start, text, replace(top, consensus="pose"))[1][-1] == hatrack
    assert follower.sentence(start, text, replace(by_intersection,
                                                  temperature=0.25))[1][-1] == hatrack
    fresh = sail.Follower(follower.parser, follower.walker)
    assert fresh.sentence(start, text, sail.SENTENCE_BY_SENTENCE)[1][-1] == hatrack
    assert follower.paragraph(start, [text], top) == hatrack
    assert follower.paragraph(start, [text], by_intersection) == lamp
    with pytest.raises(ValueError, match="consensus"):
        sail.Execution(formulas=3, ends=1, beam=1, cost_weight=0.0, consensus="heading")


def test_a_sentence_reading_takes_each_end_pose_its_formula_can_stop_at(grid):
    """"go to the end of the hall" from the easel facing north: the cheapest plan stops at the
    hatrack (the hall ends north of it); the others are further hall ends, each reached without
    passing one first, cheapest first."""
    text = "go to the end of the hall"
    follower = sail.Follower(NBestParser({text: [("at_hall_end F", -0.1)]}), sail.Walker(grid))
    start = Pose(1, 6, 0)
    one = follower.readings(start, text, sail.Execution(formulas=1, ends=1, beam=1,
                                                        cost_weight=0.0))
    several = follower.readings(start, text, sail.Execution(formulas=1, ends=sail.MAX_ENDS,
                                                            beam=1, cost_weight=1.0))
    assert [r.poses for r in one] == [(start, Pose(1, 5, 0))] == [several[0].poses]
    assert len(several) > 1 and len({r.poses[-1] for r in several}) == len(several)
    assert [r.cost for r in several] == sorted(r.cost for r in several)
    assert all("at_hall_end" in grid.graph.nodes[grid.pose_id(r.poses[-1])]["props"] and
               not any("at_hall_end" in grid.graph.nodes[grid.pose_id(p)]["props"]
                       for p in r.poses[:-1]) for r in several)


ITEMS = {"at_object_hatrack": ["hatrack"], "at_object_sofa": ["sofa"], "at_object_lamp": ["lamp"]}
PAST_THE_SOFA = "walk past the sofa to the hatrack and turn left"


def member(seed: int, info: dict | None = None) -> SemanticParser:
    """An untrained fold member: random weights (far from the initialisation, so members
    disagree), the vocabulary every member of the fold shares."""
    torch.manual_seed(seed)
    vocab = Vocabulary.build([PAST_THE_SOFA, "go to the lamp"], ITEMS)
    parser = SemanticParser(vocab, ModelConfig(max_tokens=7), info=info)
    with torch.no_grad():
        for weight in parser.network.parameters():
            weight.normal_(0.0, 1.5)
    parser.network.eval()
    return parser


def teacher_forced(parser: SemanticParser, postfix: str) -> float:
    inp = parser.encode_input(PAST_THE_SOFA)
    with torch.no_grad():
        return float(parser.sequence_log_probs(inp, [parser.token_ids(postfix, inp)])[0])


def test_an_ensemble_reads_its_members_n_best_by_their_mean_log_probability():
    """Member 0's best reading is not the ensemble's: member 1 proposes "at_object_lamp",
    which member 0 never does; scored by both (teacher-forced), its mean beats every other
    formula of the union."""
    members = [member(1), member(11)]
    own = [[c.postfix for c in m.parse(PAST_THE_SOFA, beam=3)] for m in members]
    read = Ensemble(members).parse(PAST_THE_SOFA, beam=3)
    assert read[0].postfix == "at_object_lamp" == own[1][0] and "at_object_lamp" not in own[0]
    proposed = {c.postfix for m in members
                for c in m.beam_search(m.encode_input(PAST_THE_SOFA), 3)}
    mean = {}
    for postfix in proposed:
        key = meaning(ltl.parse_postfix(postfix))
        score = sum(teacher_forced(m, postfix) for m in members) / len(members)
        mean[key] = max(mean.get(key, -float("inf")), score)
    assert {meaning(ltl.parse_postfix(c.postfix)): c.score for c in read} == pytest.approx(mean)
    assert [c.score for c in read] == pytest.approx(sorted(mean.values(), reverse=True))
    assert Ensemble(members[:1]).parse(PAST_THE_SOFA, beam=3) == \
        members[0].parse(PAST_THE_SOFA, beam=3)  # one member reads as the parser alone


def test_a_fold_folder_holds_its_ensemble_members(tmp_path):
    """MODEL/sail-<map> is member 0, member-<k>/ inside it the others; a folder without
    members is a one-parser ensemble; members of another fold or vocabulary are refused."""
    fold = {"environment": "sail", "test_map": "grid", "train_maps": ["jelly", "l"]}
    folder = tmp_path / "sail-grid"
    member(1, fold).save(folder)
    assert [len(Ensemble.load(folder).members)] == [1]
    assert isinstance(evaluate.load_any_parser(folder), SemanticParser)
    member(11, fold).save(folder / "member-1")
    loaded = Ensemble.load(folder)
    assert member_dirs(folder) == [folder, folder / "member-1"]
    assert len(evaluate.load_any_parser(folder).members) == 2  # ltl-parse, the node: all of it
    assert loaded.parse(PAST_THE_SOFA, beam=3) == \
        Ensemble([member(1), member(11)]).parse(PAST_THE_SOFA, beam=3)
    member(12, {**fold, "test_map": "l", "train_maps": ["grid", "jelly"]}).save(
        folder / "member-2")
    with pytest.raises(ValueError, match="members were trained for different things"):
        Ensemble.load(folder)
    shutil.rmtree(folder / "member-2")
    (folder / "member-x").mkdir()
    with pytest.raises(ValueError, match="member-<k>, k = 1, 2"):
        Ensemble.load(folder)
    other = SemanticParser(Vocabulary.build(["go to the lamp"], ITEMS), ModelConfig(max_tokens=7))
    with pytest.raises(ValueError, match="member 1 has another vocabulary"):
        Ensemble([member(1), other])


@pytest.mark.parametrize("name", MAP_NAMES)
def test_settrc_files_read_into_paragraphs_with_pose_trajectories(sail_dir, name):
    env, data = load_map_data(sail_dir, name)
    paragraphs, sentences, malformed = SETTRC[name]
    assert (len(data.paragraphs), len(data.instructions), data.malformed) == SETTRC[name]
    for paragraph in data.paragraphs:
        assert env.sail.positions[paragraph.start_position] == paragraph.start.node or \
            paragraph.id in {p.id for p in data.paragraphs}
        for ins in paragraph.sentences:
            assert len(ins.poses) == len(ins.actions) + 1
            assert [env.sail.move(a, act) for a, act in zip(ins.poses, ins.actions)] == \
                list(ins.poses[1:])
    if malformed:
        assert "jelly.settrc:2760: the actions end at (19, 16, 270), the trace says " \
               "(19, 16, 0)" in data.problems[0]


def test_first_settrc_block_as_read(sail_dir):
    _, data = load_map_data(sail_dir, "grid")
    first = data.paragraphs[0]
    assert (first.id, first.start_position, first.end_position) == \
           ("Cleaned-KXP_Grid0_4_2_Dirs_1", 4, 2)
    (only,) = first.sentences
    assert only.start == Pose(3, 5, 0) and only.end == Pose(3, 8, 90)
    assert only.actions[:3] == ("LEFT", "FORWARD", "FORWARD") and len(only.actions) == 14


def test_a_truncated_settrc_reports_its_broken_block(sail_dir, tmp_path):
    env = load_environment("sail-grid")
    lines = (sail_dir / "grid.settrc").read_text().splitlines()
    cut = tmp_path / "grid.settrc"
    cut.write_text("\n".join(lines[:14]) + "\n")  # ends on a sentence without its trace
    data = read_settrc(cut, env.sail, "grid")
    assert (len(data.paragraphs), data.malformed) == (1, 1)
    assert data.problems == [f"{cut}:14: block 'Cleaned-EMWC_Grid0_1_2_Dirs_1' ends with a "
                             "sentence that has no action trace (truncated?)"]
    cut.write_text("\n".join(lines[:2]) + "\n")
    with pytest.raises(ValueError, match=r"no usable instruction block \(1 malformed, first: "
                                         r".*grid.settrc:1: block 'Cleaned-KXP_Grid0_4_2_Dirs_1' "
                                         r"has 2 line\(s\)"):
        read_settrc(cut, env.sail, "grid")
    broken = lines[:3] + ["LEFT(3,5,0);FORWARD(3,5,0);(3, 4, 0)"]
    cut.write_text("\n".join(broken) + "\n")
    with pytest.raises(ValueError, match="FORWARD\\(3,5,0\\) starts at \\(3, 5, 0\\), the previous "
                                         "action ended at \\(3, 5, 270\\)"):
        read_settrc(cut, env.sail, "grid")
    with pytest.raises(ValueError, match="cannot read SAIL instructions"):
        read_settrc(tmp_path / "missing.settrc", env.sail, "grid")


@pytest.mark.parametrize("text, reason", [
    ("<map name='x' xplus='90' xminus='270' yplus='180' yminus='0'><node x='0' y='0'",
     "is not well-formed XML"),
    ("<osm version='0.6'/>", "the root element is <osm>, expected <map>"),
    ("<map xplus='90' xminus='90' yplus='180' yminus='0'/>", "each once"),
    ("<map xplus='90' yplus='180' yminus='0'/>", "heading attribute 'xminus'"),
    ("<map xplus='90' xminus='270' yplus='180' yminus='0'><node x='0' y='0' item=''/>"
     "<node x='0' y='2' item=''/><edge node1='0,0' node2='0,2' floor='blue' wall='fish'/></map>",
     "edge 0,0-0,2 does not join grid neighbours"),
    ("<map xplus='90' xminus='270' yplus='180' yminus='0'><node x='0' y='a' item=''/></map>",
     "coordinates '0','a' are not integers"),
    ("<map xplus='90' xminus='270' yplus='180' yminus='0'><node x='0' y='0' item=''/>"
     "<node x='0' y='1' item=''/><edge node1='0,0' node2='0,1' wall='fish'/></map>",
     "needs a floor and a wall"),
])
def test_bad_map_xml_gets_a_clear_error(tmp_path, text, reason):
    path = tmp_path / "map-bad.xml"
    path.write_text(text)
    with pytest.raises(MapError, match=reason.replace("(", r"\(").replace(")", r"\)")):
        read_sail_map(path)
    if text.startswith("<map"):
        with pytest.raises(MapError, match=str(path)):
            load_environment(str(path))


def test_osm_map_info_and_render_a_sail_map(sail_dir, tmp_path, capsys):
    assert cli.main(["info", "--env", "sail-grid"]) == 0
    out = capsys.readouterr().out
    assert "sail-grid: 28 intersections, 40 hall segments, 112 poses" in out
    assert "at_object_hatrack" in out and "at_steps_7" in out
    assert cli.main(["info", "--env", "sail-l", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["intersections"], info["poses"], len(info["items"])) == (34, 136, 11)
    png = tmp_path / "grid.png"
    assert cli.main(["render", "--env", "sail-grid", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert cli.main(["render", "--env", "sail-grid", "--out", str(png), "--path", "sofa"]) == 1
    assert "a SAIL map is drawn without it" in capsys.readouterr().err
    assert cli.main(["info", "--env", str(tmp_path / "nothing.xml")]) == 1


def small_corpus(sail_dir: Path, out: Path, blocks: int) -> Path:
    """The three real maps with the first `blocks` paragraphs of each .settrc, in tmp_path."""
    out.mkdir()
    for name in MAP_NAMES:
        (out / f"map-{name}.xml").write_bytes((sail_dir / f"map-{name}.xml").read_bytes())
        text = (sail_dir / f"{name}.settrc").read_text()
        (out / f"{name}.settrc").write_text("\n\n".join(text.split("\n\n")[:blocks]) + "\n")
    return out


def fold_models() -> Path:
    """The repository's models folder, which must hold the three fold models."""
    models = ROOT / "models"
    if not all((models / f"sail-{m}" / "config.json").is_file() for m in MAP_NAMES):
        pytest.fail("models/sail-grid, sail-jelly and sail-l are needed: train them with "
                    "ltl-train --sail")
    return models


def test_ltl_eval_sail_prints_tables_ii_and_iii_with_the_json_keys(sail_dir, tmp_path, capsys):
    models = fold_models()
    corpus = small_corpus(sail_dir, tmp_path / "sail", 12)
    out = tmp_path / "tables.json"
    assert evaluate.main(["--sail", str(corpus), "--model", str(models), "--json",
                          str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Table II" in printed and "Table III" in printed and "66.92" in printed
    figures = json.loads(out.read_text())
    for part in [figures, *figures["folds"].values()]:
        assert set(part["single"]) >= {"goal_accuracy", "n"}
        assert set(part["multi"]) >= {"goal_accuracy", "n"}
        for subset in ("all", "temporal"):
            assert set(part[subset]) >= {"precision", "recall", "accuracy", "edit_distance", "n"}
            assert all(0.0 <= part[subset][k] <= 1.0 for k in ("precision", "recall",
                                                                 "accuracy"))
    assert figures["multi"]["n"] == 36 and sorted(figures["folds"]) == sorted(MAP_NAMES)
    assert figures["single"]["n"] == sum(f["single"]["n"] for f in figures["folds"].values())
    assert 0.0 < figures["single"]["goal_accuracy"] <= 1.0
    assert figures["split"] == "test" and set(figures["execution"]) == {"single", "multi"}


def test_ltl_eval_sail_dev_scores_each_fold_on_its_training_maps_dev_paragraphs(
        sail_dir, tmp_path, capsys):
    """--split dev: the settings' dev figures, each fold on the paragraphs its training held
    out (one of the first 12 of each of its two training maps), never on its test map."""
    models = fold_models()
    corpus = small_corpus(sail_dir, tmp_path / "sail", 12)
    out = tmp_path / "dev.json"
    assert evaluate.main(["--sail", str(corpus), "--model", str(models), "--split", "dev",
                          "--json", str(out), "--unnamed-kinds", "steps"]) == 0
    printed = capsys.readouterr().out
    assert "the dev paragraphs of each fold's training maps" in printed
    assert "steps named only as said" in printed
    figures = json.loads(out.read_text())
    assert [figures["execution"][k]["unnamed_kinds"] for k in ("single", "multi")] == \
        [["steps"], ["steps"]]
    assert figures["split"] == "dev" and figures["multi"]["n"] == 6
    assert [f["multi"]["n"] for f in figures["folds"].values()] == [2, 2, 2]
    _, dev = sail.split_paragraphs(load_map_data(corpus, "jelly")[1].paragraphs)
    assert [p.id for _, ps, _ in sail.fold_paragraphs(corpus, "grid", "dev")[:1] for p in ps] \
        == [p.id for p in dev]
    with pytest.raises(SystemExit):
        evaluate.main(["--sail", str(corpus), "--model", str(models), "--split", "train"])
    with pytest.raises(SystemExit):
        evaluate.main(["--model", str(models), "--unnamed-kinds", "steps"])


def test_ltl_eval_sail_refuses_a_fold_model_that_saw_its_test_map(sail_dir, tmp_path, capsys):
    models = tmp_path / "models"
    assert evaluate.main(["--sail", str(sail_dir), "--model", str(models)]) == 2
    assert "no model for the grid fold" in capsys.readouterr().err
    trained_on_grid = ROOT / "models" / "sail-jelly"  # trained on the grid and L maps
    if not (trained_on_grid / "config.json").is_file():
        pytest.fail("models/sail-jelly is missing: train it with ltl-train --sail")
    shutil.copytree(trained_on_grid, models / "sail-grid")
    assert evaluate.main(["--sail", str(sail_dir), "--model", str(models)]) == 2
    assert "was trained on the grid map: a fold's model must never have seen its test map" \
        in capsys.readouterr().err
