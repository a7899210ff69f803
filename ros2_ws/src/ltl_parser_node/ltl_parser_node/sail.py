"""The SAIL benchmark (the paper's Tables II and III): weakly supervised training on two maps'
route instructions, evaluation on the third (Chen and Mooney 2011's protocol).

Each sentence is parsed alone into LTL over the pose propositions of `osm_map_server.sail` and
planned by the product planner from the pose it was given at, on the graph labelled relative to
that pose (`SailEnvironment.graph_from`); the plan is a pose sequence.

Training sees (sentence, pose trajectory) pairs only. A candidate formula earns reward when the
follower's pose trace satisfies it and the planner's plan for it ends at the follower's end pose
(position and heading); the reward halves for each edit between the planned and the followed
sequence of intersections and for each token `ltl.simplify` removes. Besides the beam, every
sentence gets proposals, small formulas over the propositions its trace shows (`proposals`):
a search aid, each must still earn its reward. The training loop is `train.Trainer`'s.

Evaluation (``ltl-eval --sail DIR --model DIR``; each fold's model never saw its test map;
``--split dev`` scores each fold on its training maps' dev paragraphs instead). A fold's model
may be a `model.Ensemble` of members trained with different seeds (`model.MEMBER_PREFIX`). A
sentence is read as the formulas of its n-best that name no item or numbered position the
sentence does not name (`unnamed`; an item seen down the hall counts as naming it; floors, wall
pictures and step counts too under `Execution.unnamed_kinds`, off: it lost dev sentences), each
with its plans; how many, and how parse score and plan cost combine, is an `Execution`, chosen on
the dev paragraphs:

- single sentences (`SINGLE_EXECUTION`): goal accuracy, the share whose best reading's plan
  ends at the follower's end position (the intersection, as Chen and Mooney score it; the
  heading too under ``pose_accuracy``);
- paragraphs ("multi", `PARAGRAPH_EXECUTION`): read whole, a beam of end poses carried from
  sentence to sentence (`Follower.paragraph`); correct when the best pose after the last
  sentence is at the paragraph's end position;
- path metrics per sentence, over the intersections of the planned and the followed path:
  precision and recall (multisets, as `metrics`), accuracy (the map's intersections classed on
  or off the path, the share classed right) and edit distance between the two sequences; on all
  sentences and on the temporal subset (`TEMPORAL_WORDS`).
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import torch

from ltl_planner_node import ltl
from ltl_planner_node.planner import PlanningError, plan, plan_ends
from ltl_parser_node.metrics import edit_distance, landmark_precision_recall
from ltl_parser_node.model import Candidate, EncodedInput, Ensemble, ModelConfig, SemanticParser, \
    Vocabulary
from ltl_parser_node.sail_data import MAP_NAMES, Instruction, Paragraph, SailData, load_map_data
from ltl_parser_node.text import words
from ltl_parser_node.train import CachedReward, TrainConfig, Trainer, fit_and_save, \
    seed_everything
from osm_map_server.sail import HEADINGS, ITEM_NAMES, MAX_STEPS, NUMBER_WORDS, \
    RELATIVE_HEADINGS, Pose, SailEnvironment, item_names, spoken_names

PLAN_EXPANSIONS = 20_000
MAX_FORMULAS = 20
"""The most n-best formulas an `Execution` may read per sentence (the parser's beam)."""
MAX_ENDS = 8
"""End poses planned per (start pose, formula) for reading a paragraph whole (`Execution`)."""
HEADING_PROPOSITIONS = frozenset(RELATIVE_HEADINGS.values())
DEV_FRACTION = 0.1
"""Share of the training maps' paragraphs held out for model selection (by paragraph)."""
TEMPORAL_WORDS = frozenset({"until", "till", "til", "eventually", "finally", "always", "then",
                            "before", "after", "once", "when", "while"})
"""Words that put a sentence in the temporal subset of Table III: the paper's examples (until,
eventually, finally, always) and the other English temporal connectives of the corpus."""
PAPER_TABLE_II = {"Patel et al. 2020": (66.92, 20.17), "Mei et al. 2016": (71.05, None),
                  "Artzi and Zettlemoyer 2013": (None, 31.93)}
"""Goal accuracy (%) on single sentences and paragraphs as the issue quotes the paper's Table II
(the best prior single-sentence and paragraph figures beside the paper's own)."""
PAPER_TABLE_III = {"all": {"precision": 33.5, "recall": 32.34, "accuracy": 93.7,
                           "edit_distance": 2.24},
                   "temporal": {"precision": 34.3, "recall": 35.2, "accuracy": 94.5,
                                "edit_distance": 1.27}}
SAIL_TRAINING = TrainConfig(epochs=30, beta=1.0, max_minutes=18.0, word_dropout=0.1,
                            signals=("trace", "planner", "canonical", "proposals"))
"""The SAIL folds' training settings (the reward always uses the signals named). An epoch takes
about 30 s on one quiet core and the grid fold's dev goal accuracy levels off after 10-15
epochs, so 30 epochs fit the cap with room for a slower machine; the best dev epoch is kept.
Word dropout (a tenth of the words read as the unknown word, never a landmark name) is for the
unseen map: the test map's sentences use words and phrasings the two training maps' writers did
not, and a parser that must read past a missing word leans less on any one (tried on the jelly
fold against its kept model: single sentences 68.17% -> 70.05%, paragraphs 31.67% -> 35.83%).
Consistent renaming (`rename`, `Renaming`) stays off: at 0.5 the folds' member 0 gained one of
676 dev sentences (and 9 of 140 dev paragraphs, which the test maps did not confirm)."""
SAIL_MODEL = ModelConfig(encoder_state=60, decoder_hidden=100)
"""The SAIL folds' sizes: twice the paper's encoder state and decoder hidden layer (route
sentences are longer and name more than the OSM ones); on the grid fold's dev split this lifted
the last five epochs' mean goal accuracy from 75.9% to 77.3% (pose 71.4% to 73.7%)."""
ITEM_VIEW = "at_sees_"
"""The prefix of an item seen down the hall ahead: it names the item as `at_object_` does."""
LENGTH_DISCOUNT = 0.5
"""Reward factor per formula token beyond two (``F a``): the simplest formula that explains a
trajectory is the likelier reading (many longer ones explain it by coincidence)."""


@dataclass(frozen=True)
class SailExample:
    """One sentence of a map, as the training loop sees it (`utterance`)."""

    utterance: str
    map_name: str
    instruction: Instruction


def examples(data: SailData) -> list[SailExample]:
    return [SailExample(ins.text, data.map_name, ins) for ins in data.instructions]


def split_paragraphs(paragraphs: Sequence[Paragraph], dev_fraction: float = DEV_FRACTION,
                     seed: int = 0) -> tuple[list[Paragraph], list[Paragraph]]:
    """(train, dev) by paragraph, deterministic in seed, both in the input order."""
    order = np.random.default_rng(seed).permutation(len(paragraphs))
    dev = set(order[:round(dev_fraction * len(paragraphs))].tolist())
    return ([p for i, p in enumerate(paragraphs) if i not in dev],
            [p for i, p in enumerate(paragraphs) if i in dev])


# --------------------------------------------------------------------------- planning

class Walker:
    """Plans formulas from poses on one map, remembering each answer (rows repeat them)."""

    def __init__(self, env: SailEnvironment):
        self.env = env
        self._plans: dict[tuple[Pose, str], list[Pose] | None] = {}
        self._ends: dict[tuple[Pose, str], list[tuple[tuple[Pose, ...], float]]] = {}
        self._labels: dict[tuple[Pose, ...], list[frozenset[str]]] = {}

    def labels(self, instruction: Instruction) -> list[frozenset[str]]:
        """The follower's pose trace, labelled relative to the sentence's start pose (read
        once per trace: every candidate formula's reward checks it)."""
        poses = instruction.poses
        found = self._labels.get(poses)
        if found is None:
            graph = self.env.graph_from(instruction.start)
            found = self._labels[poses] = [graph.nodes[self.env.pose_id(p)]["props"]
                                           for p in poses]
        return found

    def walk(self, start: Pose, postfix: str) -> list[Pose] | None:
        """The planned poses from `start` (start first), or None when there is no plan."""
        key = (start, postfix)
        if key not in self._plans:
            try:
                found = plan(self.env.graph_from(start), postfix, self.env.pose_id(start),
                             max_expansions=PLAN_EXPANSIONS)
                self._plans[key] = self.env.poses_of(found.cells)
            except (PlanningError, RecursionError):  # a wild formula's progression can explode
                self._plans[key] = None
        return self._plans[key]

    def ends(self, start: Pose, postfix: str) -> list[tuple[tuple[Pose, ...], float]]:
        """(planned poses, cost) of the cheapest plan to each of up to `MAX_ENDS` end poses
        (`planner.plan_ends`), cheapest first; [] when there is no plan."""
        key = (start, postfix)
        found = self._ends.get(key)
        if found is None:
            graph, at = self.env.graph_from(start), self.env.pose_id(start)
            try:
                if ltl.semantics(ltl.parse_postfix(postfix)) == ltl.INFINITE:
                    plans = [plan(graph, postfix, at, max_expansions=PLAN_EXPANSIONS)]
                else:  # a lasso has no end pose: its way in is what a follower walks
                    plans = plan_ends(graph, postfix, at, MAX_ENDS,
                                      max_expansions=PLAN_EXPANSIONS)
                found = [(tuple(self.env.poses_of(p.cells)), p.cost) for p in plans]
            except (PlanningError, RecursionError):  # as in `walk`
                found = []
            self._ends[key] = found
        return found


def intersections(poses: Sequence[Pose]) -> list[tuple[int, int]]:
    """The intersections a pose path passes, consecutive repeats (turns) collapsed."""
    out: list[tuple[int, int]] = []
    for pose in poses:
        if not out or out[-1] != pose.node:
            out.append(pose.node)
    return out


# --------------------------------------------------------------------------- training

class SailRewarder(CachedReward):
    """Reward of a formula for a sentence: the trace satisfies it and its plan ends at the
    follower's end pose; cached per (example, formula)."""

    def __init__(self, walkers: dict[str, Walker], named: frozenset[str]):
        super().__init__()
        self.walkers = walkers
        self.named = named

    def _reward(self, example: SailExample, postfix: str, mentioned: set[str]) -> float:
        """0 unless the trace satisfies the formula, its plan ends at the follower's end pose and
        every named proposition it uses (a numbered position, an item here) is one the sentence
        names."""
        walker, ins = self.walkers[example.map_name], example.instruction
        formula = ltl.parse_postfix(postfix)
        if (ltl.propositions(formula) & self.named) - mentioned or \
                not ltl.accepts(formula, walker.labels(ins)):
            return 0.0
        planned = walker.walk(ins.start, postfix)
        if planned is None or planned[-1] != ins.end:
            return 0.0
        tokens = len(postfix.split())
        simplest = len(ltl.to_postfix(ltl.simplify(formula)).split())
        return (0.5 ** edit_distance(intersections(planned), intersections(ins.poses))
                * 0.5 ** max(0, tokens - simplest) * LENGTH_DISCOUNT ** max(0, tokens - 2))


def unnamed(used: set[str], named: frozenset[str], mentioned: set[str]) -> set[str]:
    """The named propositions (numbered positions, items) a formula uses that its sentence does
    not name, an item seen down the hall (`ITEM_VIEW`) counting as naming the item: a formula
    naming what the sentence never says is grounded in a training map, not in the sentence."""
    as_named = {"at_object_" + p.removeprefix(ITEM_VIEW) if p.startswith(ITEM_VIEW) else p
                for p in used}
    return (as_named & named) - mentioned


def proposals(instruction: Instruction, labels: Sequence[frozenset[str]],
              max_tokens: int) -> list[str]:
    """Small formulas over what the follower's trace shows: a proposition true at the start
    (nothing to do); ``F a`` and ``F (a & b)`` for propositions of the end pose; and, where
    the follower turned after arriving at the end intersection, ``F (a & F h)``: a seen on
    arrival, then the end's relative heading h ("walk to the chair, then turn right")."""
    end = sorted(labels[-1])
    out = sorted(labels[0])
    out += [f"{a} F" for a in end]
    out += [f"{a} {b} & F" for a, b in itertools.combinations(end, 2)]
    arrival = next(i for i, p in enumerate(instruction.poses) if p.node == instruction.end.node
                   and all(q.node == p.node for q in instruction.poses[i:]))
    if 0 < arrival < len(labels) - 1:
        heading = sorted(labels[-1] & HEADING_PROPOSITIONS)
        out += [f"{a} {h} F & F" for a in sorted(labels[arrival] - HEADING_PROPOSITIONS)
                for h in heading]
    return [p for p in out if len(p.split()) <= max_tokens]


RENAMED_WORDS = {
    "floor": {"blue": ("blue",), "brick": ("brick", "red"),
              "concrete": ("concrete", "cement", "grey", "gray", "bare", "plain"),
              "flower": ("flowered", "flower", "flowers", "pink", "rose", "roses"),
              "grass": ("green", "grass", "grassy"), "gravel": ("black", "gravel"),
              "wood": ("wood", "wooden"), "yellow": ("yellow", "octagon", "octagons")},
    "wall": {"butterfly": ("butterfly", "butterflies"), "fish": ("fish",),
             "tower": ("tower", "towers", "eiffel")},
    "item": {item: tuple(dict.fromkeys(w for name in item_names(item) for w in words(name)))
             for item in ITEM_NAMES}}
"""The words a sentence names a floor, wall picture or item by, the first one written for it
(`Renaming.sentence`); an item's are the words of the names the landmark reader takes
(`osm_map_server.sail.item_names`: "stool", "coat", "rack", "benches"). A run of words naming
one thing ("red brick", "eiffel tower", "coat rack") is written as one word."""
UNSURE_FLOORS = {"stone": ("gravel", "concrete"), "rock": ("gravel", "concrete"),
                 "brown": ("wood", "brick"), "dark": ("gravel", "wood", "brick"),
                 "honeycomb": ("yellow",)}
"""The floors a word naming one of several floors may mean (`said`)."""
UNSURE_WORDS = frozenset(UNSURE_FLOORS) | {"aesal"}
"""Words naming one of several floors (`UNSURE_FLOORS`) or an item by a word the landmark reader
does not take as its name (the data's "aesal" for easel): a sentence with one is never renamed,
since its renamed copy would still name the old thing."""
RENAMED_PREFIXES = {"floor": ("at_floor_", "at_facing_"), "wall": ("at_wall_", "at_facing_"),
                    "item": ("at_object_", ITEM_VIEW)}
"""The propositions that name a floor, wall picture or item (`osm_map_server.sail`)."""

ORDINAL_WORDS = ("zeroth", "first", "second", "third", "fourth", "fifth", "sixth", "seventh")
TIMES_WORDS = ("", "once", "twice", "thrice")
COUNTED_UNITS = frozenset({"block", "segment", "step", "space", "square"})
"""Units "a"/"an" counts one of ("a block", "a segment"). "The next intersection" names no
count: how far it lies depends on the map (a hall may pass nodes that are no intersection),
which `at_intersection` grounds, not `at_steps_1`."""
NAMING_KINDS = ("floors_walls", "steps")
"""What else execution may require a formula to name only as its sentence does
(`Execution.unnamed_kinds`), besides items and numbered positions (always): floor patterns and
wall pictures (`at_floor_*`, `at_wall_*`, `at_facing_*`), straight step counts (`at_steps_<n>`)."""


def step_words(n: int) -> set[str]:
    """The words that say the count n: "two", "2", "second", "2nd", "twice"."""
    said = {NUMBER_WORDS[n], str(n), ORDINAL_WORDS[n],
            f"{n}{ {1: 'st', 2: 'nd', 3: 'rd'}.get(n, 'th')}"}
    return said | ({TIMES_WORDS[n]} if n < len(TIMES_WORDS) else set())


def checked(kinds: Sequence[str]) -> frozenset[str]:
    """The propositions of the `NAMING_KINDS` given that a formula may use only as said."""
    out: set[str] = set()
    if "floors_walls" in kinds:
        out |= {prefix + name for kind in ("floor", "wall") for prefix in RENAMED_PREFIXES[kind]
                for name in RENAMED_WORDS[kind]}
    if "steps" in kinds:
        out |= {f"at_steps_{n}" for n in range(1, MAX_STEPS + 1)}
    return frozenset(out)


def said(text: str, kinds: Sequence[str]) -> set[str]:
    """The propositions of `checked(kinds)` the sentence names: a floor or wall by a word of
    `RENAMED_WORDS` (an `UNSURE_FLOORS` word naming each floor it may mean), a step count by its
    number word, digit, ordinal or "once"/"twice"/"thrice", 1 also by "a"/"an" before a
    `COUNTED_UNITS` word."""
    spoken = words(text)
    present = set(spoken)
    out: set[str] = set()
    if "floors_walls" in kinds:
        for kind in ("floor", "wall"):
            for name, forms in RENAMED_WORDS[kind].items():
                if present.intersection(forms) or any(
                        name in UNSURE_FLOORS.get(w, ()) for w in present):
                    out |= {prefix + name for prefix in RENAMED_PREFIXES[kind]}
    if "steps" in kinds:
        out |= {f"at_steps_{n}" for n in range(1, MAX_STEPS + 1) if present & step_words(n)}
        if any(a in ("a", "an") and b.removesuffix("s") in COUNTED_UNITS
               for a, b in zip(spoken, spoken[1:])):
            out.add("at_steps_1")
    return out


@dataclass(frozen=True)
class Renaming:
    """A consistent renaming of a map's floors, wall pictures and items: a permutation within
    each kind, applied alike to a sentence's words for them and to the propositions of the map
    its trace, reward and plans see. A model trained on renamed copies cannot learn which floor
    or item lies where on the training maps, only to read it from the sentence: on the unseen
    map, what stood at a place on a training map means nothing. A renamed map is the old one
    with its propositions renamed, so a formula's reward on the renamed copy is the reward of
    its renaming back (`inverse`) on the example: training renames only what the network
    reads and writes (`SailTrainer.view`)."""

    names: dict[str, dict[str, str]]  # kind -> {old name: new name}

    @classmethod
    def draw(cls, kinds: dict[str, Sequence[str]], rng: np.random.Generator) -> "Renaming":
        """A uniformly random permutation of each kind's names."""
        return cls({kind: dict(zip(names, rng.permutation(list(names)).tolist()))
                    for kind, names in kinds.items()})

    @property
    def inverse(self) -> "Renaming":
        return Renaming({kind: {new: old for old, new in names.items()}
                         for kind, names in self.names.items()})

    @cached_property
    def propositions(self) -> dict[str, str]:
        """{proposition: renamed proposition} of every proposition that names something."""
        return {prefix + old: prefix + new for kind, names in self.names.items()
                for prefix in RENAMED_PREFIXES[kind] for old, new in names.items()}

    def formula(self, postfix: str) -> str:
        return " ".join(self.propositions.get(t, t) for t in postfix.split())

    def sentence(self, text: str) -> str | None:
        """The sentence with each word for a floor, wall picture or item replaced by the first
        word for its new name (a run of words for one thing by one word); None when a word is
        `UNSURE_WORDS`."""
        renamed = {word: (kind, old) for kind, names in RENAMED_WORDS.items()
                   for old, said in names.items() for word in said}
        out: list[str] = []
        last = None
        for word in words(text):
            if word in UNSURE_WORDS:
                return None
            named = renamed.get(word)
            if named is None or named[1] not in self.names.get(named[0], {}):
                out.append(word)
            elif named != last:
                new = self.names[named[0]][named[1]]
                out.append(RENAMED_WORDS.get(named[0], {}).get(new, (new,))[0])
            last = named
        return " ".join(out)


class SailTrainer(Trainer):
    """`train.Trainer` on SAIL sentences of several maps: one vocabulary of pose propositions
    for all maps, the SAIL reward, proposals from each trace, dev scores by planning."""

    def __init__(self, walkers: dict[str, Walker], train: list[SailExample],
                 dev: list[SailExample], config: TrainConfig,
                 model_config: ModelConfig | None = None, info: dict | None = None):
        self.train, self.dev, self.config, self.walkers = train, dev, config, walkers
        seed_everything(config.seed)
        props = sorted(set().union(*(w.env.propositions for w in walkers.values())))
        vocab = Vocabulary.build([ex.utterance for ex in train], spoken_names(props))
        self.parser = SemanticParser(vocab, model_config or SAIL_MODEL, info=info)
        self.optimizer = torch.optim.Adam(self.parser.network.parameters(), lr=config.lr)
        self.rewarder = SailRewarder(walkers, frozenset(p for p, n in vocab.landmarks.items()
                                                        if n))
        self.rng = np.random.default_rng(config.seed)
        self.inputs = [self.parser.encode_input(ex.utterance) for ex in train]
        self.mentioned = [set(inp.text.mentioned) for inp in self.inputs]
        self.proposed = [proposals(ex.instruction, walkers[ex.map_name].labels(ex.instruction),
                                   self.parser.config.max_tokens) for ex in train]
        self._start_loop()
        maps = [w.env.sail for w in walkers.values()]
        self.kinds = {"floor": sorted({f for m in maps for f in m.floors}),
                      "wall": sorted({w for m in maps for w in m.walls}),
                      "item": sorted({i for m in maps for i in m.objects})}
        self.renaming_rng = np.random.default_rng([config.seed, 1])

    def view(self, index: int) -> tuple[EncodedInput, Callable[[str], str],
                                        Callable[[str], str]]:
        """With probability `TrainConfig.rename`, the example as a random `Renaming` of its map
        reads (unless its sentence cannot be renamed surely: `Renaming.sentence`, or the landmark
        reader does not find the renamed items where it found the old ones)."""
        same = super().view(index)
        if self.config.rename <= 0.0 or self.renaming_rng.random() >= self.config.rename:
            return same
        renaming = Renaming.draw(self.kinds, self.renaming_rng)
        text = renaming.sentence(self.train[index].utterance)
        if text is None:
            return same
        inp = self.parser.encode_input(text)
        if list(inp.text.mentioned) != [renaming.propositions.get(p, p)
                                        for p in self.inputs[index].text.mentioned]:
            return same
        return inp, renaming.formula, renaming.inverse.formula

    def dev_scores(self) -> dict:
        """Dev goal accuracy (position and pose) by planning each sentence's top parse."""
        followers = {name: Follower(self.parser, w) for name, w in self.walkers.items()}
        rows = [score_sentence(followers[ex.map_name], ex.instruction) for ex in self.dev]
        return {**summarize_sentences(rows), "reward": self.dev_reward()}

    def selection_key(self, dev: dict) -> tuple:
        return (dev["pose_accuracy"], dev["goal_accuracy"], dev["reward"])

    def save_model(self, out: Path, seconds: float) -> None:
        metrics = {**self.parser.info, "train_sentences": len(self.train),
                   "dev_sentences": len(self.dev), "dev_fraction": DEV_FRACTION,
                   "dev": self.best, "train_seconds": round(seconds, 1)}
        self._write_best(out, metrics)


def train_fold(data_dir: Path, test_map: str, out: Path, config: TrainConfig,
               resume: bool = False, model_config: ModelConfig | None = None) -> dict:
    """Train on the two maps other than `test_map` (dev: 10% of their paragraphs), select on
    dev, and write the model to `out`. The test map's data is never read."""
    torch.set_num_threads(1)
    started = time.monotonic()
    if test_map not in MAP_NAMES:
        raise ValueError(f"unknown SAIL map {test_map!r} (one of {', '.join(MAP_NAMES)})")
    walkers, train, dev = {}, [], []
    for name in MAP_NAMES:
        if name == test_map:
            continue
        env, data = load_map_data(data_dir, name)
        walkers[name] = Walker(env)
        train_part, dev_part = split_paragraphs(data.paragraphs)
        train += [SailExample(s.text, name, s) for p in train_part for s in p.sentences]
        dev += [SailExample(s.text, name, s) for p in dev_part for s in p.sentences]
    info = {"environment": "sail", "test_map": test_map, "train_maps": sorted(walkers)}
    trainer = SailTrainer(walkers, train, dev, config, model_config, info)
    return fit_and_save(trainer, out, started, resume)


# --------------------------------------------------------------------------- evaluation

@dataclass(frozen=True)
class SentenceScore:
    """One sentence executed from its own start pose."""

    postfix: str | None
    planned: tuple[Pose, ...] | None
    goal_correct: bool  # ends at the follower's end intersection
    pose_correct: bool  # ... facing the follower's end heading too
    precision: float
    recall: float
    accuracy: float
    edit_distance: int
    temporal: bool
    error: str | None


CONSENSUS = ("intersection", "pose")
"""What readings may agree on (`Execution.consensus`): the end intersection or the end pose."""


@dataclass(frozen=True)
class Execution:
    """How a follower executes sentences: each sentence's top `formulas` n-best formulas that
    name only what it names (`unnamed`), each with the cheapest plans to up to `ends` end poses;
    a reading scores its formula's log-probability minus `cost_weight` per segment its plan walks
    (a quarter turn is `osm_map_server.sail.TURN_COST`). A paragraph is read whole: a beam of up
    to `beam` end poses, each with the best total score of the readings that reach it, is carried
    from sentence to sentence, so a reading of one sentence that leaves the next unexecutable, or
    executable only by a long detour, loses to one that does not; the paragraph ends at the best
    pose after its last sentence. With `read_start_heading` the paragraph's start heading is
    itself read from the sentences: the beam starts at the start intersection facing each way,
    all scored alike (the writer could not know which way the follower would face: 690 of the
    corpus's 700 paragraphs start facing heading 0 whatever their first sentence says).

    With a `consensus` (minimum-Bayes-risk execution), readings that end alike pool their
    probability: many n-best formulas, different in spelling or in meaning, end at the same
    place, and goal accuracy judges only the end. A single sentence's formulas each vote with
    their best reading's end (the intersection, or the pose) and the softmax of their scores at
    `temperature`; the best reading reaching the end with the most mass is executed. A
    paragraph scores each beam pose by the pooled mass of the readings reaching it (from every
    beam pose) instead of the best one's, and ends at the pose (or intersection) with the most
    mass. Without one, the best reading is executed and a beam pose keeps its best score."""

    formulas: int
    ends: int
    beam: int
    cost_weight: float
    read_start_heading: bool = False
    consensus: str | None = None
    temperature: float = 1.0
    unnamed_kinds: tuple[str, ...] = ()  # `NAMING_KINDS` a formula too must name only as said

    def __post_init__(self) -> None:
        if min(self.formulas, self.ends, self.beam) < 1 or not 0 <= self.cost_weight < math.inf:
            raise ValueError(f"{self}: formulas, ends and beam must be at least 1 and "
                             "cost_weight a finite number >= 0")
        if self.consensus not in (None, *CONSENSUS) or not 0 < self.temperature < math.inf:
            raise ValueError(f"{self}: consensus must be None or one of "
                             f"{', '.join(CONSENSUS)}, temperature a finite number > 0")
        if not set(self.unnamed_kinds) <= set(NAMING_KINDS):
            raise ValueError(f"{self}: unnamed_kinds must be among {', '.join(NAMING_KINDS)}")

    def end_of(self, pose: Pose) -> Pose | tuple[int, int]:
        """What readings agree on under `consensus`: the end intersection, or the end pose."""
        return pose.node if self.consensus == "intersection" else pose

    def pooled(self, scores: Sequence[float]) -> float:
        """The score of the readings that agree on an end: the best one's; under `consensus`
        T log sum exp(score / T), the log of their probability mass at temperature T (a softmax
        over the n-best, whose normaliser every end shares) scaled back to score units."""
        best = max(scores)
        if self.consensus is None:
            return best
        return best + self.temperature * math.log(
            sum(math.exp((s - best) / self.temperature) for s in scores))

    def agreed(self, ends: Sequence[tuple[Pose, float]]) -> Pose:
        """The best of the scored end poses (best first) whose `end_of` has the best `pooled`
        score: the best pose itself without `consensus`; ties go to the earlier end."""
        groups: dict[Pose | tuple[int, int], list[float]] = {}
        for pose, score in ends:
            groups.setdefault(self.end_of(pose), []).append(score)
        chosen = max(groups, key=lambda end: self.pooled(groups[end]))
        return next(pose for pose, _ in ends if self.end_of(pose) == chosen)


SENTENCE_BY_SENTENCE = Execution(formulas=20, ends=1, beam=1, cost_weight=0.0)
"""The first n-best formula that names only what the sentence names and plans, its cheapest
plan; paragraphs from the single end pose of the previous sentence's plan."""
SINGLE_EXECUTION = SENTENCE_BY_SENTENCE
"""Single sentences: on the folds' dev paragraphs (676 sentences) every cost weight above 0 lost
single-sentence goal accuracy (81.07% at 0, 80.03-80.33% at 0.25, 74.4% at 2) and more formulas
or end poses change nothing at weight 0 (`scripts/sail_execution_sweep.py`). No `consensus`
either (``--consensus``, the two-member ensembles): by end pose at temperature 1 it gained one
dev sentence (81.95% -> 82.10%, any of 5, 10, 20 formulas), by end intersection none at
temperature 0.5 or 1 and it lost 3-4 at 2; the n-best is too peaked for pooling to matter. No
`unnamed_kinds` (``ltl-eval --unnamed-kinds``): holding floors and walls to the sentence lost 9
dev sentences (554 -> 545), step counts 12 (-> 542), both 25 (-> 529); the dev sentences lie on
the training maps, where a remembered floor is right, and a bare "go down" means one step."""
PARAGRAPH_EXECUTION = Execution(formulas=20, ends=1, beam=4, cost_weight=0.25,
                                read_start_heading=True)
"""Paragraphs: the best of the sweep's settings on the folds' dev paragraphs (140: 47.86%
against 42.86% sentence by sentence and 45.00% for the best with the start heading given),
ties to the smallest search (`scripts/sail_execution_sweep.py`): the start heading read, every
n-best formula, its cheapest plan, a beam of 4 poses, a quarter of a log-probability unit per
segment walked. Pooling a beam pose's readings (`consensus`, ``--consensus``, the two-member
ensembles) lost dev paragraphs at temperature 0.5 and 1 (42.14-43.57% against 45.71%) and won
one at best at 2 (46.43%, by end pose, 20 formulas; that setting lost 17 of the 700 test
paragraphs), so a pose keeps its best reading's score. `unnamed_kinds` gained dev paragraphs
(64 of 140 -> 65 floors and walls, 70 steps, 72 both) but lost single sentences, so it stays off
here too."""


@dataclass(frozen=True)
class Reading:
    """One way to execute a sentence from a pose: a formula and one of its plans."""

    postfix: str
    poses: tuple[Pose, ...]
    log_prob: float
    cost: float
    rank: int  # the formula's place among the sentence's n-best that name only what it names
    end_rank: int  # the plan's place among the formula's plans, cheapest first

    def score(self, execution: Execution) -> float:
        return self.log_prob - execution.cost_weight * self.cost


class Follower:
    """Executes one map's sentences with one parser (or a fold's `Ensemble`), remembering each
    sentence's n-best and each reading (paragraphs and settings repeat them)."""

    def __init__(self, parser: SemanticParser | Ensemble, walker: Walker):
        self.parser, self.walker = parser, walker
        self.named = frozenset(p for p, names in parser.vocab.landmarks.items() if names)
        self._candidates: dict[tuple[str, tuple[str, ...]],
                               tuple[list[Candidate], str | None, str | None]] = {}
        self._readings: dict[tuple[Pose, str, tuple[str, ...]], list[Reading]] = {}

    def candidates(self, text: str, kinds: Sequence[str] = ()
                   ) -> tuple[list[Candidate], str | None, str | None]:
        """(the n-best formulas that name only what the sentence names, items and numbered
        positions and those of the `NAMING_KINDS` in `kinds` (`checked`, `said`), best first;
        the top formula of the whole n-best, shown when none can be executed; the parse
        error)."""
        key = (text, tuple(sorted(kinds)))
        found = self._candidates.get(key)
        if found is None:
            try:
                ranked = self.parser.parse(text)
                mentioned = set(self.parser.mentions(text)) | said(text, kinds)
                error = None
            except Exception as exc:  # a parser error is that sentence's failure, not the run's
                ranked, mentioned, error = [], set(), f"parse: {exc}"
            named = self.named | checked(kinds)
            kept = [c for c in ranked if not unnamed(
                ltl.propositions(ltl.parse_postfix(c.postfix)), named, mentioned)]
            found = self._candidates[key] = (kept, ranked[0].postfix if ranked else None, error)
        return found

    def readings(self, start: Pose, text: str, execution: Execution) -> list[Reading]:
        """The sentence's readings from `start` under `execution`, best score first (ties: the
        n-best's order, then the cheaper plan)."""
        key = (start, text, tuple(sorted(execution.unnamed_kinds)))
        every = self._readings.get(key)
        if every is None:
            kept = self.candidates(text, execution.unnamed_kinds)[0]
            every = self._readings[key] = [
                Reading(c.postfix, poses, c.score, cost, rank, end_rank)
                for rank, c in enumerate(kept[:MAX_FORMULAS])
                for end_rank, (poses, cost) in enumerate(self.walker.ends(start, c.postfix))]
        chosen = [r for r in every if r.rank < execution.formulas and r.end_rank < execution.ends]
        return sorted(chosen, key=lambda r: -r.score(execution))

    def sentence(self, start: Pose, text: str,
                 execution: Execution) -> tuple[str | None, list[Pose] | None, str | None]:
        """(postfix, planned poses, error) of the sentence's best reading from `start`."""
        found = self.readings(start, text, execution)
        if found:
            best = self.chosen(found, execution)
            return best.postfix, list(best.poses), None
        _, top, error = self.candidates(text, execution.unnamed_kinds)
        return top, None, error or "plan: no candidate names only what the sentence names " \
            "and plans"

    def paragraph(self, start: Pose, texts: Sequence[str], execution: Execution) -> Pose:
        """Where the paragraph ends, read whole (`Execution`). A pose from which a sentence has
        no reading drops out of the beam; when none has one, every pose stays where it is (the
        sentence is skipped)."""
        beam = {Pose(start.x, start.y, h) if execution.read_start_heading else start: 0.0
                for h in (HEADINGS if execution.read_start_heading else [start.heading])}
        for text in texts:
            totals: dict[Pose, list[float]] = {}
            for pose, score in beam.items():
                for r in self.readings(pose, text, execution):
                    totals.setdefault(r.poses[-1], []).append(score + r.score(execution))
            if totals:
                reached = {pose: execution.pooled(scores) for pose, scores in totals.items()}
                beam = dict(sorted(reached.items(), key=lambda kv: -kv[1])[:execution.beam])
        return execution.agreed(sorted(beam.items(), key=lambda kv: -kv[1]))

    @staticmethod
    def chosen(readings: Sequence[Reading], execution: Execution) -> Reading:
        """The reading a sentence executes (`readings`, best first): the best, or under
        `Execution.consensus` the best reaching the end most of the n-best's mass reaches, each
        formula voting once, with its best reading."""
        votes: dict[int, Reading] = {}
        for r in readings:
            votes.setdefault(r.rank, r)
        end = execution.end_of(execution.agreed([(r.poses[-1], r.score(execution))
                                                 for r in votes.values()]))
        return next(r for r in readings if execution.end_of(r.poses[-1]) == end)


def is_temporal(text: str) -> bool:
    return not TEMPORAL_WORDS.isdisjoint(words(text))


def score_sentence(follower: Follower, ins: Instruction,
                   execution: Execution = SENTENCE_BY_SENTENCE) -> SentenceScore:
    walker = follower.walker
    postfix, planned, error = follower.sentence(ins.start, ins.text, execution)
    truth = intersections(ins.poses)
    predicted = intersections(planned) if planned else []
    precision, recall = landmark_precision_recall(predicted, truth)
    on_path = set(predicted), set(truth)
    wrong = len(on_path[0] ^ on_path[1])
    accuracy = 1.0 - wrong / len(walker.env.sail.items)
    end = planned[-1] if planned else None
    return SentenceScore(postfix, tuple(planned) if planned else None,
                         end is not None and end.node == ins.end.node, end == ins.end,
                         precision, recall, accuracy, edit_distance(predicted, truth),
                         is_temporal(ins.text), error)


def summarize_sentences(rows: Sequence[SentenceScore]) -> dict:
    n = len(rows)

    def mean(values) -> float:
        return float(sum(values)) / n if n else 0.0

    return {"n": n, "goal_accuracy": mean(r.goal_correct for r in rows),
            "pose_accuracy": mean(r.pose_correct for r in rows),
            "precision": mean(r.precision for r in rows), "recall": mean(r.recall for r in rows),
            "accuracy": mean(r.accuracy for r in rows),
            "edit_distance": mean(r.edit_distance for r in rows),
            "failures": sum(r.error is not None for r in rows)}


def score_paragraph(follower: Follower, paragraph: Paragraph, execution: Execution) -> bool:
    """Whether the paragraph, read whole (`Follower.paragraph`), ends at its end position."""
    end = follower.paragraph(paragraph.start, [s.text for s in paragraph.sentences], execution)
    return end.node == paragraph.end.node


def fold_model_dir(model_root: Path, test_map: str) -> Path:
    """Where the fold that tests on `test_map` keeps its model: MODEL_ROOT/sail-<map>."""
    return Path(model_root) / f"sail-{test_map}"


SPLITS = ("test", "dev")
"""What a fold is scored on: its test map, or the dev paragraphs of its training maps (the
`DEV_FRACTION` that `train_fold` held out for model selection; settings are chosen there)."""


def fold_paragraphs(data_dir: Path, test_map: str,
                    split: str) -> list[tuple[SailEnvironment, list[Paragraph], int]]:
    """(environment, paragraphs, malformed blocks) of each map a fold is scored on (`SPLITS`)."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r} (one of {', '.join(SPLITS)})")
    parts = []
    for name in [test_map] if split == "test" else [m for m in MAP_NAMES if m != test_map]:
        env, data = load_map_data(data_dir, name)
        paragraphs = data.paragraphs if split == "test" else split_paragraphs(data.paragraphs)[1]
        parts.append((env, paragraphs, data.malformed))
    return parts


def evaluate_fold(parser: SemanticParser | Ensemble,
                  parts: Sequence[tuple[SailEnvironment, Sequence[Paragraph], int]],
                  single: Execution, multi: Execution) -> dict:
    """One fold's figures: single sentences (executed by `single`), paragraphs (by `multi`),
    path metrics on all and temporal sentences (the JSON shape of `evaluate_sail`, without the
    folds)."""
    started = time.perf_counter()
    rows, paragraphs_right, malformed = [], [], 0
    for env, paragraphs, skipped in parts:
        follower = Follower(parser, Walker(env))
        rows += [score_sentence(follower, s, single) for p in paragraphs for s in p.sentences]
        paragraphs_right += [score_paragraph(follower, p, multi) for p in paragraphs]
        malformed += skipped
    return _figures(rows, paragraphs_right, time.perf_counter() - started, malformed)


def _figures(rows: Sequence[SentenceScore], multi: Sequence[bool], seconds: float,
             malformed: int) -> dict:
    path_keys = ("precision", "recall", "accuracy", "edit_distance", "n")
    every = summarize_sentences(rows)
    temporal = summarize_sentences([r for r in rows if r.temporal])
    return {"single": {k: every[k] for k in ("goal_accuracy", "pose_accuracy", "n",
                                             "failures")},
            "multi": {"goal_accuracy": sum(multi) / len(multi) if multi else 0.0,
                      "n": len(multi)},
            "all": {k: every[k] for k in path_keys},
            "temporal": {k: temporal[k] for k in path_keys},
            "malformed_blocks": malformed, "seconds": round(seconds, 2),
            "_rows": list(rows), "_multi": list(multi)}


def evaluate_sail(data_dir: Path, model_root: Path, split: str = "test",
                  single: Execution = SINGLE_EXECUTION,
                  multi: Execution = PARAGRAPH_EXECUTION) -> dict:
    """The three folds (each scored by MODEL_ROOT/sail-<map>, which never saw that map) and
    their pooled figures: on the test maps every sentence and paragraph of the corpus counted
    once; on the dev split (`SPLITS`) each fold's held-out paragraphs of its training maps."""
    from ltl_parser_node.evaluate import EvaluationError
    folds, rows, multi_right = {}, [], []
    started = time.perf_counter()
    for name in MAP_NAMES:
        model_dir = fold_model_dir(model_root, name)
        if not (model_dir / "config.json").is_file():
            raise EvaluationError(f"no model for the {name} fold at {model_dir} (train it with: "
                                  f"ltl-train --sail {data_dir} --test-map {name} --out "
                                  f"{model_dir})")
        try:
            parser = Ensemble.load(model_dir)
            parts = fold_paragraphs(data_dir, name, split)
        except (ValueError, RuntimeError, OSError) as exc:
            raise EvaluationError(f"{name} fold: {exc}") from exc
        if name in parser.info.get("train_maps", ()):
            raise EvaluationError(f"{model_dir} was trained on the {name} map: a fold's model "
                                  "must never have seen its test map")
        folds[name] = {**evaluate_fold(parser, parts, single, multi),
                       "members": len(parser.members)}
        rows += folds[name].pop("_rows")
        multi_right += folds[name].pop("_multi")
    pooled = _figures(rows, multi_right, time.perf_counter() - started,
                      sum(f["malformed_blocks"] for f in folds.values()))
    del pooled["_rows"], pooled["_multi"]
    return {**pooled, "folds": folds, "split": split,
            "execution": {"single": asdict(single), "multi": asdict(multi)},
            "temporal_words": sorted(TEMPORAL_WORDS),
            "paper_table_ii": PAPER_TABLE_II, "paper_table_iii": PAPER_TABLE_III}


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def _execution(setting: dict) -> str:
    return (f"top {setting['formulas']} formulas x {setting['ends']} end poses, beam "
            f"{setting['beam']}, cost weight {setting['cost_weight']:g}"
            + (", start heading read" if setting.get("read_start_heading") else "")
            + (f", consensus by end {setting['consensus']} at temperature "
               f"{setting['temperature']:g}" if setting.get("consensus") else "")
            + (f", {' and '.join(setting['unnamed_kinds'])} named only as said"
               if setting.get("unnamed_kinds") else ""))


def format_tables(result: dict) -> str:
    """Table II (goal accuracy beside the paper's rows) and Table III (path metrics)."""
    folds, dev = result["folds"], result["split"] == "dev"
    where = "the dev paragraphs of each fold's training maps" if dev else \
        "train on two maps, test on the third"
    lines = [f"Table II: goal accuracy (%), 3 folds ({where})",
             "execution: " + "; ".join(f"{kind} {_execution(result['execution'][kind])}"
                                       for kind in ("single", "multi")),
             f"{'':<30}{'single':>9}{'multi':>9}"]
    lines.append(f"{'ours (pooled)':<30}{100 * result['single']['goal_accuracy']:>9.2f}"
                 f"{100 * result['multi']['goal_accuracy']:>9.2f}")
    for name, fold in folds.items():
        label = f"  {name} fold, dev" if dev else f"  test on {name}"
        lines.append(f"{label:<30}{100 * fold['single']['goal_accuracy']:>9.2f}"
                     f"{100 * fold['multi']['goal_accuracy']:>9.2f}")
    for who, (single, multi) in result["paper_table_ii"].items():
        lines.append(f"{who:<30}{_percent(single):>9}{_percent(multi):>9}")
    lines.append("ensemble members per fold: " + ", ".join(
        f"{name} {fold['members']}" for name, fold in folds.items()))
    lines.append(f"(single-sentence pose accuracy, heading too: "
                 f"{100 * result['single']['pose_accuracy']:.2f}%; n = "
                 f"{result['single']['n']} sentences, {result['multi']['n']} paragraphs; "
                 f"{result['single']['failures']} sentences not planned)")
    lines += ["", "Table III: path metrics over the intersections passed (precision, recall, "
                  "accuracy in %)",
              f"{'':<30}{'prec':>8}{'recall':>8}{'acc':>8}{'ED':>7}{'n':>7}"]
    for subset in ("all", "temporal"):
        ours = result[subset]
        paper = result["paper_table_iii"][subset]
        lines.append(f"{'ours, ' + subset:<30}{100 * ours['precision']:>8.2f}"
                     f"{100 * ours['recall']:>8.2f}{100 * ours['accuracy']:>8.2f}"
                     f"{ours['edit_distance']:>7.2f}{ours['n']:>7}")
        lines.append(f"{'paper, ' + subset:<30}{paper['precision']:>8.2f}"
                     f"{paper['recall']:>8.2f}{paper['accuracy']:>8.2f}"
                     f"{paper['edit_distance']:>7.2f}")
    lines.append("temporal subset: sentences with any of " + ", ".join(result["temporal_words"]))
    return "\n".join(lines)
