"""ltl-train-general: one parser for every map, trained weakly on pooled cities and patterns.

    ltl-train-general --data ../shared/data/rss2020-osm --patterns runs/patterns \\
        --out models/general [--exclude CITY] [--targets trajectory|formula] [--init DIR] \\
        [--workers N]

The general parser's outputs are operators and landmark slots (the k-th distinct landmark the
instruction names), so nothing in it belongs to one map: at decode time the slots are grounded
to the environment's propositions through the mention pointer. It trains on

- the paper's ten cities (less ``--exclude``): the train split of each train.tsv, real human
  instructions with their trajectories, rewarded by the city signals of `train.Rewarder`
  (trace, prefix, planner, mention, cover, canonical) on the city's own map;
- synthetic instructions of every mission pattern (`ltl-annotate --patterns`), each with
  trajectories that satisfy its intent and trajectories that break each of its constraints.
  A formula is rewarded when it accepts every satisfying trajectory, cut to a fifth for each
  breaking one it accepts, halved for each named landmark it leaves out and each token it
  wastes.

No human-written LTL is read. The search proposes, besides the beam's candidates, every pattern
family over the named landmarks (`patterns.proposals`); they too must earn their reward.
``--targets formula`` also rewards the annotator's own intent formula outright (the ablation the
README reports: trajectories only vs formula-targeted). ``--init DIR`` starts from a trained
general parser (its vocabulary and weights): a map's own model built on the general one, e.g.
models/helsinki fine-tuned on the annotator's Helsinki trajectories and the patterns.

``--workers N`` trains on N processes of one thread each (`parallel`: each owns a share of the
instructions, the gradients are summed before every step): 2 workers read 1.39 times the
instructions per second of one early in epoch 1 (models/general/README.md, session 15), the
faster waiting for the slower at each step. The budget is CPU time per worker, which such waits
do not use, so wall time runs ahead of it.

Model selection: the mean of the cities' dev goal accuracy (by planning) and the share of dev
pattern instructions whose top parse is consistent with all their trajectories; no label.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from ltl_parser_node.annotate import LandmarkMap, PatternExample, read_patterns
from ltl_parser_node.data import DEV_FRACTION, DEV_SEED, Example, load_city_dir, \
    split_by_trajectory
from ltl_parser_node.evaluate import city_dirs, evaluate
from ltl_parser_node.model import GENERAL_CONFIG, ModelConfig, SemanticParser, Vocabulary
from ltl_parser_node.parallel import SOLO, Group, launch, stratified_order
from ltl_parser_node.patterns import holds, proposals as pattern_proposals
from ltl_parser_node.text import LandmarkMatcher, encode_text
from ltl_parser_node.train import CHECKPOINT_FILE, DEFAULT_SIGNALS, CachedReward, CityTask, \
    Rewarder, TrainConfig, Trainer, proposals, run_training, seed_everything
from ltl_planner_node import ltl
from osm_map_server.environment import load_environment

SLOTS = 8
"""Landmark slots of the general parser: instructions naming more distinct landmarks are
refused (the service says so)."""
TARGETS = ("trajectory", "formula")
MEMORY_SIZE = 16
"""Rewarded formulas remembered per instruction, the best kept: pattern instructions find
dozens, and each costs a forward pass per update."""
PATTERN_DEV_FRACTION = 0.08


@dataclass(frozen=True)
class Row:
    """One training instruction: a city row (city index and its example) or a pattern one."""

    utterance: str
    city: int | None
    example: Example | PatternExample


BREAKING_ACCEPTED = 0.2
"""The reward's factor for each breaking trajectory a formula accepts. At 0.5 the readings that
ignore one constraint (an ordered visit read as a sequence, a strict order without its
no-return part) kept half the training weight of an instruction between them, and the model
learned them as readily as the right one."""


def pattern_reward(example: PatternExample, postfix: str, mentioned: set[str]) -> float:
    """1 for a formula that accepts every satisfying trajectory and rejects every breaking
    one (lassos under infinite-trace semantics: a patrol is what its cycle repeats); 0 if it
    rejects a satisfying one or cannot be checked on one (ltl.ProgressionTooLarge); times
    BREAKING_ACCEPTED for each breaking one accepted, halved for each named landmark left out
    and each token that ltl.simplify removes."""
    formula = ltl.parse_postfix(postfix)
    try:
        if not all(holds(formula, t) for t in example.positive):
            return 0.0
        wrong = sum(holds(formula, t) for t in example.negative)
    except ltl.ProgressionTooLarge:
        return 0.0
    simplest = len(ltl.to_postfix(ltl.simplify(formula)).split())
    return BREAKING_ACCEPTED ** wrong * 0.5 ** (len(mentioned - ltl.propositions(formula))
                                                + max(0, len(postfix.split()) - simplest))


class PatternRewarder(CachedReward):
    """`pattern_reward`, cached per (row index, formula) like the city rows' `Rewarder`."""

    def _reward(self, example: PatternExample, postfix: str, mentioned: set[str]) -> float:
        return pattern_reward(example, postfix, mentioned)


def fine_tuned(init: SemanticParser, info: dict) -> SemanticParser:
    """A trainable copy of a general parser (its vocabulary, configuration and weights), its
    info recording what it was built on."""
    if not init.vocab.is_general or init.vocab.slots != SLOTS:
        raise ValueError(f"--init needs a general parser with {SLOTS} landmark slots")
    parser = SemanticParser(init.vocab, init.config,
                            info={**info, "built_on": init.info.get("cities", [])})
    parser.network.load_state_dict(init.network.state_dict())
    return parser


class GeneralTrainer(Trainer):
    """The training loop over pooled city rows and pattern instructions. Its time budget is
    CPU time of this process (one thread), so that a run does the same work on a busy
    machine as on an idle one; metrics.json records the wall-clock time too."""

    clock = staticmethod(time.process_time)

    def __init__(self, cities: list[CityTask], city_rows: list[list[Example]],
                 city_dev: list[list[Example]], maps: dict[str, LandmarkMap],
                 pattern_rows: list[PatternExample], pattern_dev: list[PatternExample],
                 config: TrainConfig, model_config: ModelConfig, targets: str,
                 init: SemanticParser | None = None):
        if targets not in TARGETS:
            raise ValueError(f"targets must be one of {TARGETS}, got {targets!r}")
        self.config, self.targets_kind = config, targets
        seed_everything(config.seed)
        self.cities = cities
        self.tables = {m.name: m.table() for m in maps.values()}
        self.dev_set = DevSet(cities, city_dev, pattern_dev, self.tables)
        self.matchers = {name: LandmarkMatcher(table) for name, table in self.tables.items()}
        self.city_matchers = [LandmarkMatcher(c.landmark_names()) for c in cities]
        self.train = [Row(ex.utterance, i, ex) for i, rows in enumerate(city_rows) for ex in rows]
        self.train += [Row(ex.utterance, None, ex) for ex in pattern_rows]
        info = {"environment": "general", "targets": targets,
                "cities": [c.data.city for c in cities], "pattern_examples": len(pattern_rows)}
        if init is None:
            encoded = [encode_text(r.utterance, self._matcher(r), "canonical")
                       for r in self.train]
            self.parser = SemanticParser(Vocabulary.general(encoded, SLOTS), model_config,
                                         info=info)
        else:
            self.parser = fine_tuned(init, info)
        self.optimizer = torch.optim.Adam(self.parser.network.parameters(), lr=config.lr)
        self.rewarders = [Rewarder(c, config.signals) for c in cities]
        self.rng = np.random.default_rng(config.seed)
        self.inputs = [self.parser.encode_input(r.utterance, self._matcher(r))
                       for r in self.train]
        self.mentioned = [set(inp.text.mentioned) for inp in self.inputs]
        max_tokens = self.parser.config.max_tokens
        self.proposed = [proposals(inp.text.mentioned[:SLOTS], max_tokens) if r.city is not None
                         else sorted(set(pattern_proposals(inp.text.mentioned[:SLOTS], max_tokens)
                                         + proposals(inp.text.mentioned[:SLOTS], max_tokens)))
                         for r, inp in zip(self.train, self.inputs)]
        self.pattern_rewarder = PatternRewarder()
        self._start_loop()

    def _matcher(self, row: Row) -> LandmarkMatcher:
        return (self.city_matchers[row.city] if row.city is not None
                else self.matchers[row.example.map_name])

    def reward(self, index: int, postfix: str) -> float:
        row = self.train[index]
        if row.city is not None:
            return self.rewarders[row.city](index, row.example, postfix, self.mentioned[index])
        return self.pattern_rewarder(index, row.example, postfix, self.mentioned[index])

    def targets(self, index: int) -> dict[str, float]:
        row = self.train[index]
        if self.targets_kind != "formula" or row.city is not None:
            return {}
        wanted = ltl.propositions(ltl.parse_postfix(row.example.formula))
        groundable = set(self.inputs[index].grounding.values())
        return {row.example.formula: 1.0} if wanted <= groundable else {}

    def epoch_order(self) -> list[int]:
        """This epoch's order of the training examples, the same in every worker: drawn from
        the seed and the epoch alone, batch by batch one example of each residue class mod the
        batch size (`stratified_order`), so that workers get equal shares of each batch."""
        rng = np.random.default_rng([self.config.seed, self.epoch])
        return stratified_order(len(self.train), self.config.batch_size, rng)

    def dev_scores(self) -> dict:
        return self.dev_set.scores(self.parser, self.config.beam, self.group)

    def selection_key(self, dev: dict) -> tuple:
        return dev["score"], dev["goal_accuracy"]

    def save_model(self, out: Path, seconds: float, wall_seconds: float = 0.0,
                   worker_seconds: Sequence[float] = ()) -> None:
        """The kept weights and metrics.json; ``seconds``: CPU time of all workers together,
        ``worker_seconds`` each one's."""
        metrics = {"environment": "general", "split": "dev", "dev_fraction": DEV_FRACTION,
                   "dev_seed": DEV_SEED, "targets": self.targets_kind,
                   "cities": [c.data.city for c in self.cities],
                   "train_examples": len(self.train),
                   "dev_examples": self.dev_set.size,
                   "dev": self.best, "train_cpu_seconds": round(seconds, 1),
                   "train_wall_seconds": round(wall_seconds, 1),
                   "worker_cpu_seconds": [round(s, 1) for s in worker_seconds or [seconds]]}
        self._write_best(out, metrics)


def load_cities(data_dir: Path, exclude: Sequence[str] = ()) \
        -> tuple[list[CityTask], list[list[Example]], list[list[Example]]]:
    """The cities of data_dir (less ``exclude``): each one's task, train rows and dev rows
    (`split_by_trajectory`, the split every city model used)."""
    cities, city_rows, city_dev = [], [], []
    for directory in city_dirs(data_dir):
        if directory.name in exclude:
            continue
        data = load_city_dir(directory)
        cities.append(CityTask(data, load_environment(str(directory / "landmarks.json"))))
        train, dev = split_by_trajectory(data.examples, DEV_FRACTION, DEV_SEED)
        city_rows.append(train)
        city_dev.append(dev)
    return cities, city_rows, city_dev


def split_patterns(examples: Sequence[PatternExample], max_patterns: int | None = None) \
        -> tuple[list[PatternExample], list[PatternExample]]:
    """The first ``max_patterns`` pattern examples as (train, dev): dev is their first
    PATTERN_DEV_FRACTION."""
    examples = list(examples[:max_patterns] if max_patterns is not None else examples)
    n_dev = round(PATTERN_DEV_FRACTION * len(examples))
    return examples[n_dev:], examples[:n_dev]


@dataclass
class DevSet:
    """What model selection scores a general parser on, with no label: cities' dev rows and
    dev pattern instructions with their trajectories (``tables``: each pattern map's
    landmark names)."""

    cities: list[CityTask]
    city_dev: list[list[Example]]
    patterns: list[PatternExample]
    tables: dict[str, dict]

    @property
    def size(self) -> int:
        return sum(map(len, self.city_dev)) + len(self.patterns)

    def scores(self, parser: SemanticParser, beam: int, group: Group = SOLO) -> dict:
        """Cities: dev goal accuracy, a row counting only if its top reading is also a run of
        the row's flight (`ltl.is_run`: a flight that ends is no run of a recurrence, though
        the plan of a patrol of the goal ends there), and edit distance (averaged over cities;
        "planned_goal_accuracy" is the plain one, Table IV's); patterns: the share of dev
        instructions whose top parse fits all their trajectories; "score" their mean (the
        cities' alone without patterns). With workers, each scores its share (`_shares`) and
        the parts are gathered: one worker took 27 s for the dev pass after 106 s of training
        (4,688 instructions, early in epoch 1), and the lead alone would idle the others."""
        mine = self._shares(group.size)[group.rank]
        part = ({self.cities[i].data.city: _city_scores(parser, self.cities[i], self.city_dev[i])
                 for i in mine}, self._patterns_fitting(parser, beam, group))
        parts = group.gather(part)
        found = {city: r for cities, _ in parts for city, r in cities.items()}
        per_city = {t.data.city: found[t.data.city] for t in self.cities if t.data.city in found}
        scored = list(per_city.values())

        def mean(key: str) -> float:
            return sum(r[key] for r in scored) / max(1, len(scored))

        goal = mean("goal_accuracy")
        result = {"goal_accuracy": goal, "planned_goal_accuracy": mean("planned_goal_accuracy"),
                  "edit_distance": mean("edit_distance"),
                  "cities": {c: round(r["goal_accuracy"], 4) for c, r in per_city.items()},
                  "cities_planned": {c: r["planned_goal_accuracy"] for c, r in per_city.items()},
                  "cities_edit": {c: r["edit_distance"] for c, r in per_city.items()},
                  "score": goal}
        if self.patterns:
            patterns = sum(fits for _, fits in parts) / len(self.patterns)
            result.update(patterns_consistent=patterns, score=(goal + patterns) / 2)
        return result

    def _shares(self, workers: int) -> list[list[int]]:
        """The cities (indices, those with dev rows) each worker scores: the largest first to
        the least loaded, so the shares take about as long."""
        shares: list[list[int]] = [[] for _ in range(workers)]
        load = [0] * workers
        for i in sorted((i for i, dev in enumerate(self.city_dev) if dev),
                        key=lambda i: -len(self.city_dev[i])):
            w = load.index(min(load))
            shares[w].append(i)
            load[w] += len(self.city_dev[i])
        return shares

    def _patterns_fitting(self, parser: SemanticParser, beam: int, group: Group) -> int:
        """How many of this worker's dev pattern instructions (every size-th) the top parse
        fits."""
        mine, fits = self.patterns[group.rank::group.size], 0
        if not mine:
            return 0
        parser.network.eval()
        with torch.no_grad():
            for ex in mine:
                bound = parser.with_landmarks(self.tables[ex.map_name])
                inp = bound.encode_input(ex.utterance)
                found = bound.beam_search(inp, beam)
                fits += bool(found) and pattern_reward(ex, found[0].postfix,
                                                       set(inp.text.mentioned)) == 1.0
        return fits


def _city_scores(parser, task: CityTask, dev: Sequence[Example]) -> dict:
    """`evaluate` of a city's dev rows, its goal accuracy counting a row only if the top
    reading is a run of the row's flight ("planned_goal_accuracy": the plain one)."""
    result = evaluate(parser, task.data, dev, task.env, rows=True)
    rows = result.pop("rows")
    right = sum(row["goal_correct"] and _is_run(row["postfix"], task.trace(ex.trajectory))
                for ex, row in zip(dev, rows))
    return {**result, "planned_goal_accuracy": result["goal_accuracy"],
            "goal_accuracy": right / len(dev)}


def _is_run(postfix: str, trace: Sequence[set[str]]) -> bool:
    """`ltl.is_run` of a reading, False when its progression is too large to check."""
    try:
        return ltl.is_run(ltl.parse_postfix(postfix), trace)
    except ltl.ProgressionTooLarge:
        return False


def train_general(data_dir: Path, patterns_dir: Path | None, out: Path, config: TrainConfig, *,
                  exclude: Sequence[str] = (), targets: str = "trajectory",
                  max_patterns: int | None = None, resume: bool = False,
                  model_config: ModelConfig = GENERAL_CONFIG,
                  init: Path | None = None, workers: int = 1) -> dict:
    """Train the general parser on the cities of data_dir (less ``exclude``) and the pattern
    examples of patterns_dir, from scratch or from the general parser in ``init``, on
    ``workers`` processes; select on their dev parts; write it to ``out``."""
    return launch(workers, _train_general, data_dir, patterns_dir, out, config, exclude,
                  targets, max_patterns, resume, model_config, init)


def _train_general(group: Group, data_dir: Path, patterns_dir: Path | None, out: Path,
                   config: TrainConfig, exclude: Sequence[str], targets: str,
                   max_patterns: int | None, resume: bool, model_config: ModelConfig,
                   init: Path | None) -> dict:
    """`train_general` as one worker of ``group``."""
    torch.set_num_threads(1)
    started, wall = time.process_time(), time.monotonic()
    cities, city_rows, city_dev = load_cities(data_dir, exclude)
    maps, examples = read_patterns(patterns_dir) if patterns_dir is not None else ({}, [])
    pattern_rows, pattern_dev = split_patterns(examples, max_patterns)
    trainer = GeneralTrainer(cities, city_rows, city_dev, maps, pattern_rows, pattern_dev,
                             config, model_config, targets,
                             SemanticParser.load(init) if init is not None else None)
    trainer.join(group)
    if resume and (out / CHECKPOINT_FILE).is_file():
        trainer.load_checkpoint(out)
        started -= 60.0 * trainer.history[-1]["minutes"] if trainer.history else 0.0
    best = trainer.fit(out, started)
    cpu = group.gather(time.process_time() - started)
    if group.lead:
        trainer.save_model(out, sum(cpu), time.monotonic() - wall, cpu)
    return best


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ltl-train-general", description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True,
                    help="folder of city folders (landmarks.json, train.tsv, paths.json)")
    ap.add_argument("--patterns", type=Path,
                    help="folder written by ltl-annotate --patterns (patterns.jsonl, maps.json)")
    ap.add_argument("--out", type=Path, required=True, help="model directory to write")
    ap.add_argument("--exclude", default="", help="comma-separated cities to leave out")
    ap.add_argument("--targets", choices=TARGETS, default="trajectory",
                    help="trajectory: rewards from trajectories only; formula: the "
                         "annotator's intent formulas rewarded too")
    ap.add_argument("--max-patterns", type=int, help="use only the first N pattern examples")
    ap.add_argument("--seed", type=int, default=TrainConfig.seed)
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--max-minutes", type=float, default=40.0)
    ap.add_argument("--word-dropout", type=float, default=0.1)
    ap.add_argument("--beam", type=int, default=12, help="training beam (parsing uses 20)")
    ap.add_argument("--lr", type=float, default=TrainConfig.lr,
                    help="Adam learning rate (the paper's 0.001); a fine-tune from --init may "
                         "want less, so that it does not walk away from what it starts with")
    ap.add_argument("--decay-epochs", type=int, default=0, metavar="N",
                    help="over the last N of --epochs, let the lr fall geometrically to "
                         "--lr-end, reached in the last epoch (default 0: a constant lr)")
    ap.add_argument("--lr-end", type=float, default=TrainConfig.lr_end,
                    help="the last epoch's lr under --decay-epochs")
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    ap.add_argument("--workers", type=int, default=1,
                    help="training processes of one thread each (default 1); the batch size "
                         f"({TrainConfig.batch_size}) must be a multiple; --max-minutes is CPU "
                         "time per worker")
    ap.add_argument("--keep-epochs", action="store_true",
                    help="also write each epoch's model to OUT/epochs/e<N>, to select later")
    ap.add_argument("--init", type=Path,
                    help="start from this trained general parser (vocabulary and weights)")
    ap.add_argument("--alt", action="store_true",
                    help="also reward rejecting each row's alternative path: sound for "
                         "ltl-annotate data, whose alternative breaks the intent by construction "
                         "(it crosses the avoided landmark), not for the paper's cities")
    args = ap.parse_args(argv)
    if args.workers < 1 or TrainConfig.batch_size % args.workers:
        ap.error(f"--workers takes a divisor of the batch size {TrainConfig.batch_size}")
    signals = DEFAULT_SIGNALS + ("alt",) if args.alt else DEFAULT_SIGNALS
    config = TrainConfig(epochs=args.epochs, seed=args.seed, signals=signals,
                         max_minutes=args.max_minutes, word_dropout=args.word_dropout,
                         beam=args.beam, lr=args.lr, memory_size=MEMORY_SIZE,
                         decay_epochs=args.decay_epochs, lr_end=args.lr_end,
                         keep_epochs=args.keep_epochs)
    return run_training("ltl-train-general", args.out, lambda: train_general(
        args.data, args.patterns, args.out, config,
        exclude=[c for c in args.exclude.split(",") if c], targets=args.targets,
        max_patterns=args.max_patterns, resume=args.resume, init=args.init,
        workers=args.workers))


if __name__ == "__main__":
    sys.exit(main())
