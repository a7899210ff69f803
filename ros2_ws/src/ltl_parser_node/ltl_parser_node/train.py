"""Weakly supervised training from (instruction, trajectory) pairs: no LTL label is ever seen.

Following Guu et al. 2017 (the paper's reference [20]): for each instruction, randomised
(epsilon-greedy) beam search proposes formulas; a formula earns reward when the trajectory
satisfies it; the update raises the probability of the rewarded candidates with the
beta-meritocratic objective (beta = 1 is maximum marginal likelihood, beta = 0 spreads the
gradient evenly over the rewarded candidates). Rewards are cached per (example, postfix), and
every rewarded formula found is remembered for its example, so a good parse once found keeps
receiving credit (a memory buffer, as in MAPO).

Weak signals (each can be switched off, see `SIGNALS`), none of which uses an LTL label:
- trace:   the trajectory's landmark trace [{at_a}, {at_b}, ...] satisfies the formula (the paper);
- alt:     the alternative path annotators were told to exclude does not satisfy it;
- prefix:  no proper prefix of the trace satisfies it (the task ends where the trajectory does);
- planner: the planner's path for the formula from the trajectory's start ends at its goal;
           each edit between the planned and the true landmark sequence halves the reward;
- mention: each proposition the instruction does not mention halves the reward;
- cover:   each landmark the instruction mentions but the formula leaves out halves it;
- canonical: each token the formula loses under ltl.simplify halves it (F F x, G F x ...: the
           trajectory cannot tell them from F x, and a syntactic Occam prior can);
- proposals: besides the beam, candidates are proposed from the mentioned landmarks: "visit them
  in this order" formulas for their orderings, and "... never over the one left out" (a search
  aid: they still have to earn reward; cover then prefers avoiding a named, unvisited landmark
  to ignoring it).

Model selection uses dev goal accuracy computed by planning, never an LTL label.
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import random
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import torch
from tqdm import tqdm

from ltl_planner_node import ltl
from ltl_planner_node.planner import PlanningError, plan
from ltl_parser_node.data import DEV_FRACTION, DEV_SEED, CityData, Example, load_city, \
    split_by_trajectory
from ltl_parser_node.evaluate import evaluate
from ltl_parser_node.metrics import edit_distance
from ltl_parser_node.model import EncodedInput, ModelConfig, SemanticParser, Vocabulary
from ltl_parser_node.parallel import SOLO, Group, WorkerError
from osm_map_server.environment import Environment, load_environment

SIGNALS = ("trace", "alt", "prefix", "planner", "mention", "cover", "canonical", "proposals")
DEFAULT_SIGNALS = ("trace", "prefix", "planner", "mention", "cover", "canonical", "proposals")
"""All but alt: most alternative paths only add a detour landmark, so excluding them rejects
every plain ordered-visit formula, and instructions rarely say what to avoid (see the report)."""
MAX_PERMUTED = 4
CHECKPOINT_FILE, METRICS_FILE = "checkpoint.pt", "metrics.json"
EPOCHS_DIR = "epochs"
PLAN_EXPANSIONS = 20_000


@dataclass
class TrainConfig:
    """Training settings; the optimiser ones are the paper's (Adam, lr 0.001, mini-batch 8)."""

    epochs: int = 6
    batch_size: int = 8
    lr: float = 1e-3
    beam: int = 20
    epsilon: float = 0.1
    beta: float = 0.0
    memory: bool = True
    signals: tuple[str, ...] = DEFAULT_SIGNALS
    seed: int = 0
    max_minutes: float = 9.0
    word_dropout: float = 0.0
    memory_size: int = 0  # rewarded formulas remembered per example (the best); 0: all
    rename: float = 0.0  # SAIL: share of examples read renamed each time (`sail.Renaming`)
    decay_epochs: int = 0  # the last epochs over which lr falls to lr_end (`epoch_lr`); 0: none
    lr_end: float = 1e-4
    keep_epochs: bool = False  # also write each epoch's model to OUT/epochs/e<N>, to select later


def epoch_lr(config: TrainConfig, epoch: int) -> float:
    """The learning rate of epoch ``epoch`` (from 1): ``config.lr``, then over the last
    ``decay_epochs`` of ``config.epochs`` falling geometrically to ``lr_end`` in the last. At a
    constant lr the dev goal of a general parser swung by 2.5 points from epoch to epoch, so
    which epoch selection kept was luck; small late steps settle it."""
    full = config.epochs - config.decay_epochs
    if config.decay_epochs <= 0 or epoch <= full:
        return config.lr
    done = min(epoch - full, config.decay_epochs) / config.decay_epochs
    return config.lr * (config.lr_end / config.lr) ** done


@dataclass
class CityTask:
    """A city's examples with its environment, and the cached facts training needs per example."""

    data: CityData
    env: Environment
    propositions: dict[int, str] = field(init=False)  # landmark id -> proposition

    def __post_init__(self) -> None:
        self.propositions = {int(lm["id"]): self.env.landmark(int(lm["id"])).proposition
                             for lm in self.data.landmarks}

    def landmark_names(self) -> dict[str, list[str]]:
        """{proposition: [name, aliases...]} for the parser's vocabulary."""
        return {lm.proposition: [lm.name, *lm.aliases] for lm in self.env.landmarks}

    def trace(self, ids: Sequence[int]) -> list[set[str]]:
        return [{self.propositions[i]} for i in ids]

    def start_cell(self, example: Example) -> int:
        return self.env.landmark(example.trajectory[0]).cell


class CachedReward:
    """A reward of a formula for a training example, cached per (example index, formula): beam
    search proposes the same formulas epoch after epoch. Subclasses compute it in `_reward`."""

    def __init__(self) -> None:
        self._cache: dict[tuple[int, str], float] = {}

    def __call__(self, index: int, example: Any, postfix: str, mentioned: set[str]) -> float:
        key = (index, postfix)
        if key not in self._cache:
            try:
                self._cache[key] = self._reward(example, postfix, mentioned)
            except ltl.ProgressionTooLarge:  # too large to check on the trace: rejected
                self._cache[key] = 0.0
        return self._cache[key]

    def _reward(self, example: Any, postfix: str, mentioned: set[str]) -> float:
        raise NotImplementedError


class Rewarder(CachedReward):
    """Reward of a formula for an example under the chosen weak signals, cached."""

    def __init__(self, task: CityTask, signals: Sequence[str]):
        unknown = set(signals) - set(SIGNALS)
        if unknown:
            raise ValueError(f"unknown signal(s) {sorted(unknown)}; known: {', '.join(SIGNALS)}")
        super().__init__()
        self.task = task
        self.signals = frozenset(signals)
        self._plans: dict[tuple[int, str], list[str] | None] = {}

    def planned_landmarks(self, start: int, postfix: str) -> list[str] | None:
        """Landmark names along the planner's path for the formula (None: no plan), cached."""
        key = (start, postfix)
        if key not in self._plans:
            try:
                self._plans[key] = plan(self.task.env.graph, postfix, start,
                                        max_expansions=PLAN_EXPANSIONS).landmarks
            except (PlanningError, RecursionError):  # progression of a wild formula can explode
                self._plans[key] = None
        return self._plans[key]

    def _reward(self, example: Example, postfix: str, mentioned: set[str]) -> float:
        formula = ltl.parse_postfix(postfix)
        trace = self.task.trace(example.trajectory)
        s = self.signals
        if "trace" in s and not ltl.is_run(formula, trace):
            return 0.0
        if "alt" in s and example.alt_trajectory and \
                ltl.is_run(formula, self.task.trace(example.alt_trajectory)):
            return 0.0
        if "prefix" in s and any(ltl.is_run(formula, trace[:n]) for n in range(1, len(trace))):
            return 0.0
        reward = 1.0
        if "planner" in s:
            truth = self.task.data.landmark_names(example.trajectory)
            planned = self.planned_landmarks(self.task.start_cell(example), postfix)
            if not planned or planned[-1] != truth[-1]:
                return 0.0
            reward *= 0.5 ** edit_distance(planned, truth)
        if "mention" in s:
            reward *= 0.5 ** len(ltl.propositions(formula) - mentioned)
        if "cover" in s:
            reward *= 0.5 ** len(mentioned - ltl.propositions(formula))
        if "canonical" in s:
            simplest = len(ltl.to_postfix(ltl.simplify(formula)).split())
            reward *= 0.5 ** max(0, len(postfix.split()) - simplest)
        return reward


def sequence_formula(props: Sequence[str], anchored: bool) -> str:
    """Postfix of "visit props in this order": p1 & F (p2 & F (...)), or F (...) unanchored."""
    f: ltl.Formula = props[-1]
    for p in reversed(props[:-1]):
        f = ("&", p, ("F", f))
    return ltl.to_postfix(f if anchored else ("F", f))


def proposals(mentioned: Sequence[str], max_tokens: int) -> list[str]:
    """Ordered-visit formulas over the mentioned landmarks: every ordering of them (up to
    MAX_PERMUTED landmarks; else the mention order and its reverse) and the mention order with
    one landmark left out, then also avoiding the one left out ("go to A, never over X" names
    X but must not visit it); anchored at the start or not. Only those within max_tokens."""
    if not mentioned:
        return []
    orders: set[tuple[str, ...]] = set()
    if len(mentioned) <= MAX_PERMUTED:
        orders.update(itertools.permutations(mentioned))
    else:
        orders.update({tuple(mentioned), tuple(reversed(mentioned))})
    if len(mentioned) > 1:
        orders.update(tuple(mentioned[:i]) + tuple(mentioned[i + 1:])
                      for i in range(len(mentioned)))
    out = []
    for order in sorted(orders):
        left_out = [m for m in mentioned if m not in order]
        for anchored in (True, False):
            visit = sequence_formula(order, anchored)
            out.append(visit)
            if left_out:
                out.append(visit + "".join(f" {m} ! G &" for m in left_out))
    return [p for p in out if len(p.split()) <= max_tokens]


def _same(postfix: str) -> str:
    return postfix


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


class Trainer:
    """The training loop for one city; state is checkpointed after every epoch. The time
    budget (max_minutes) is read on ``clock``: wall-clock time here. Run by one of a `Group`
    of workers (`join`), it trains on its own examples and agrees with the others at each
    step (`parallel`); alone (`SOLO`) every such call is a no-op."""

    clock = staticmethod(time.monotonic)
    group: Group = SOLO

    def __init__(self, task: CityTask, train: list[Example], dev: list[Example],
                 config: TrainConfig, model_config: ModelConfig | None = None):
        self.task, self.train, self.dev, self.config = task, train, dev, config
        seed_everything(config.seed)
        vocab = Vocabulary.build([ex.utterance for ex in train], task.landmark_names())
        self.parser = SemanticParser(vocab, model_config or ModelConfig(),
                                     info={"environment": task.data.city,
                                           "landmarks": str(task.data.landmarks_path)})
        self.optimizer = torch.optim.Adam(self.parser.network.parameters(), lr=config.lr)
        self.rewarder = Rewarder(task, config.signals)
        self.rng = np.random.default_rng(config.seed)
        self.inputs: list[EncodedInput] = [self.parser.encode_input(ex.utterance) for ex in train]
        self.mentioned = [set(inp.text.mentioned) for inp in self.inputs]
        self.proposed = [proposals(inp.text.mentioned, self.parser.config.max_tokens)
                         for inp in self.inputs]
        self._start_loop()

    def _start_loop(self) -> None:
        """What the training loop grows and a checkpoint keeps besides the weights and the
        optimizer: the remembered rewards, the epoch count, the history, the best epoch."""
        self.memory: dict[int, dict[str, float]] = {}
        self.epoch = 0
        self.history: list[dict] = []
        self.best: dict | None = None
        self.best_state: dict | None = None

    def join(self, group: Group) -> None:
        """Train as one of ``group``'s workers: the lead's weights, and an exploration and
        dropout stream of this worker's own (the lead keeps the one a single process has)."""
        self.group = group
        if group.rank:
            self.rng = np.random.default_rng([self.config.seed, group.rank])
            torch.manual_seed(self.config.seed + 7919 * group.rank)
        group.broadcast_(self.parser.network.parameters())

    # ------------------------------------------------------------------ one update

    def example_loss(self, index: int) -> tuple[torch.Tensor | None, bool, bool]:
        """Loss for one example, whether its best beam candidate is rewarded, and whether any
        candidate is."""
        (inp, to_view, from_view), net = self.view(index), self.parser.network
        net.eval()
        with torch.no_grad():
            beam = self.parser.beam_search(inp, self.config.beam, self.config.epsilon, self.rng)
        postfixes = [from_view(c.postfix) for c in beam]
        if "proposals" in self.config.signals:
            postfixes += self.proposed[index]
        rewards = {p: self.reward(index, p) for p in postfixes}
        best_rewarded = bool(beam) and rewards[postfixes[0]] > 0
        found = {p: r for p, r in rewards.items() if r > 0}
        found.update(self.targets(index))
        if self.config.memory:
            remembered = self.memory.setdefault(index, {})
            remembered.update(found)
            size = self.config.memory_size
            if size and len(remembered) > size:  # keep the best: they carry the gradient
                kept = sorted(remembered.items(), key=lambda kv: -kv[1])[:size]
                self.memory[index] = remembered = dict(kept)
            found = dict(remembered)
        if not found:
            return None, best_rewarded, False
        net.train()
        postfixes = sorted(found)
        log_p = self.parser.sequence_log_probs(self._dropped(inp),
                                               [self.parser.token_ids(to_view(p), inp)
                                                for p in postfixes])
        log_r = torch.tensor([math.log(found[p]) for p in postfixes])
        weights = torch.softmax(self.config.beta * log_p.detach() + log_r, dim=0)
        return -(weights * log_p).sum(), best_rewarded, True

    def view(self, index: int) -> tuple[EncodedInput, Callable[[str], str],
                                        Callable[[str], str]]:
        """How the network reads example ``index`` this time: the input, and the maps of a
        formula to and from the names that input uses (rewards, proposals and memory keep the
        example's own names). Here always the example itself (`sail.SailTrainer` renames)."""
        return self.inputs[index], _same, _same

    def reward(self, index: int, postfix: str) -> float:
        """The weak-signal reward of a formula for training example ``index``."""
        return self.rewarder(index, self.train[index], postfix, self.mentioned[index])

    def targets(self, index: int) -> dict[str, float]:
        """Formulas rewarded whatever the search found (none: trajectories only)."""
        return {}

    def _dropped(self, inp: EncodedInput) -> EncodedInput:
        """The input with each word replaced by the unknown word with probability
        word_dropout, so that the parser learns to read past words it never saw."""
        p = self.config.word_dropout
        if p <= 0.0:
            return inp
        drop = torch.from_numpy(self.rng.random(len(inp.word_ids)) < p) & (inp.flags[:, 0] == 0)
        return dataclasses.replace(inp, word_ids=torch.where(drop, torch.ones_like(
            inp.word_ids), inp.word_ids))

    def dev_reward(self) -> float:
        """Mean weak-signal reward of the top parse over the dev split: no label, and the
        tie-breaker of model selection when goal accuracy saturates (on easy data it cannot
        see whether the named avoid clauses are kept)."""
        total = 0.0
        self.parser.network.eval()
        with torch.no_grad():
            for i, example in enumerate(self.dev):
                inp = self.parser.encode_input(example.utterance)
                beam = self.parser.beam_search(inp, self.config.beam, 0.0, self.rng)
                if beam:  # dev rows keyed -1, -2, ... apart from the training rows' rewards
                    total += self.rewarder(-1 - i, example, beam[0].postfix,
                                           set(inp.text.mentioned))
        return total / max(1, len(self.dev))

    def dev_scores(self) -> dict:
        """ltl-eval's figures on the dev split, and the mean weak reward of the top parse."""
        dev = evaluate(self.parser, self.task.data, self.dev, self.task.env)
        dev["reward"] = self.dev_reward()
        return dev

    def selection_key(self, dev: dict) -> tuple:
        """What model selection maximises: dev goal accuracy, then the dev reward."""
        return dev["goal_accuracy"], dev.get("reward", 0.0)

    def epoch_order(self) -> list[int]:
        """This epoch's order of the training examples: a permutation from the trainer's own
        stream, so the per-city and SAIL recipes (one process) train as they always did
        (`GeneralTrainer`, which runs on workers, shares one order between them)."""
        return [int(i) for i in self.rng.permutation(len(self.train))]

    def run_epoch(self, deadline: float) -> dict:
        order, size = self.epoch_order(), self.config.batch_size
        if size % self.group.size:
            raise ValueError(f"the batch size {size} must be a multiple of the workers "
                             f"({self.group.size})")
        params = list(self.parser.network.parameters())
        total_loss, rewarded_top, rewarded_any, n = 0.0, 0, 0, 0
        bar = tqdm(range(0, len(order), size), desc=f"epoch {self.epoch + 1}", file=sys.stderr,
                   leave=False, mininterval=2.0, disable=not self.group.lead)
        for start in bar:
            losses = []
            for index in (i for i in order[start:start + size] if self.group.owns(i)):
                loss, top, any_ = self.example_loss(index)
                rewarded_top += top
                rewarded_any += any_
                n += 1
                if loss is not None:
                    losses.append(loss)
            self.optimizer.zero_grad()
            batch_loss = torch.stack(losses).sum() / size if losses else None
            if batch_loss is not None:  # divided by the whole batch: the workers' grads sum
                batch_loss.backward()
            with_loss, loss_sum, late = self.group.sum_grads_(params, [
                len(losses), float(batch_loss.detach()) if batch_loss is not None else 0.0,
                self.clock() > deadline])
            if with_loss:  # no example of the batch found a rewarded formula: no step
                self.optimizer.step()
                total_loss += loss_sum
            bar.set_postfix(loss=f"{total_loss / max(1, start // size + 1):.3f}",
                            reward=f"{rewarded_top / max(1, n):.2f}",
                            dev=f"{self.best['goal_accuracy']:.3f}" if self.best else "-")
            if late:
                break
        rewarded_top, rewarded_any, n = self.group.sum([rewarded_top, rewarded_any, n])
        return {"loss": total_loss / max(1, math.ceil(n / size)),
                "reward_rate": rewarded_top / max(1, n), "found_rate": rewarded_any / max(1, n),
                "examples": int(n)}

    # ------------------------------------------------------------------ loop, files

    def fit(self, out: Path, started: float) -> dict:
        deadline = started + 60.0 * self.config.max_minutes
        while self.epoch < self.config.epochs and not self.group.any(self.clock() >= deadline):
            lr = epoch_lr(self.config, self.epoch + 1)
            for group in self.optimizer.param_groups:
                group["lr"] = lr
            wall = time.monotonic()
            stats = {**self.run_epoch(deadline), "lr": lr}
            self.epoch += 1
            trained = time.monotonic()
            dev = self.dev_scores()
            stats.update(epoch=self.epoch, minutes=(self.clock() - started) / 60.0,
                         train_wall_seconds=round(trained - wall, 1),
                         dev_wall_seconds=round(time.monotonic() - trained, 1),
                         **{f"dev_{k}": v for k, v in dev.items()
                            if isinstance(v, (float, dict))})  # dicts: per city
            self.history.append(stats)
            if self.best is None or self.selection_key(dev) > self.selection_key(self.best):
                self.best = {**dev, "epoch": self.epoch}
                self.best_state = {k: v.clone()
                                   for k, v in self.parser.network.state_dict().items()}
            if self.config.keep_epochs and self.group.lead:
                self.parser.save(out / EPOCHS_DIR / f"e{self.epoch}")
            if self.group.lead:
                tqdm.write(f"epoch {self.epoch}: loss {stats['loss']:.3f} reward rate "
                           f"{stats['reward_rate']:.3f} found {stats['found_rate']:.3f} dev "
                           f"goal {dev['goal_accuracy']:.3f} edit {dev['edit_distance']:.2f} "
                           f"({stats['minutes']:.1f} min)", file=sys.stderr)
            self.save_checkpoint(out)
        return self.best or {}

    def save_checkpoint(self, out: Path) -> None:
        """Written by the lead, with every worker's memory and random streams (gathered)."""
        memory = {str(k): v for part in self.group.gather(self.memory) for k, v in part.items()}
        rngs = self.group.gather(self.rng.bit_generator.state)
        torch_rngs = self.group.gather(torch.get_rng_state())
        if not self.group.lead:
            return
        state = {"network": self.parser.network.state_dict(),
                 "optimizer": self.optimizer.state_dict(), "epoch": self.epoch,
                 "rng": rngs[0], "torch_rng": torch_rngs[0],
                 "worker_rngs": rngs, "worker_torch_rngs": torch_rngs, "memory": memory,
                 "history": self.history, "best": self.best, "best_state": self.best_state,
                 "vocab_words": self.parser.vocab.words}
        out.mkdir(parents=True, exist_ok=True)
        torch.save(state, out / CHECKPOINT_FILE)

    def load_checkpoint(self, out: Path) -> None:
        state = torch.load(out / CHECKPOINT_FILE, weights_only=True)
        if state.get("vocab_words", self.parser.vocab.words) != self.parser.vocab.words:
            raise ValueError(f"{out / CHECKPOINT_FILE} was written with another vocabulary: "
                             "the data or the way text is read changed since; train afresh")
        self.parser.network.load_state_dict(state["network"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.epoch = int(state["epoch"])
        rank, rngs = self.group.rank, state.get("worker_rngs", [state["rng"]])
        if len(rngs) == self.group.size:  # else (other worker count) a fresh stream but lead's
            self.rng.bit_generator.state = rngs[rank]
            torch.set_rng_state(state.get("worker_torch_rngs", [state["torch_rng"]])[rank])
        elif self.group.lead:
            self.rng.bit_generator.state = state["rng"]
            torch.set_rng_state(state["torch_rng"])
        self.memory = {int(k): dict(v) for k, v in state["memory"].items()
                       if self.group.owns(int(k))}
        self.history = list(state["history"])
        self.best, self.best_state = state["best"], state["best_state"]

    def save_model(self, out: Path, seconds: float) -> None:
        metrics = {"city": self.task.data.city, "split": "dev",
                   "dev_fraction": DEV_FRACTION, "dev_seed": DEV_SEED,
                   "train_examples": len(self.train), "dev_examples": len(self.dev),
                   "dev": self.best, "train_seconds": round(seconds, 1)}
        self._write_best(out, metrics)

    def _write_best(self, out: Path, metrics: dict) -> None:
        """The best epoch's weights (the last epoch's when none was kept) and metrics.json:
        ``metrics``, then the training config and the history."""
        if self.best_state is not None:
            self.parser.network.load_state_dict(self.best_state)
        self.parser.save(out)
        metrics = {**metrics, "train_config": asdict(self.config), "history": self.history}
        (out / METRICS_FILE).write_text(json.dumps(metrics, indent=1) + "\n")


def train_city(landmarks: Path, tsv: Path, out: Path, config: TrainConfig,
               resume: bool = False, model_config: ModelConfig | None = None) -> dict:
    """Train a parser for one city on the train split, select on dev, write it to `out`."""
    torch.set_num_threads(1)
    started = time.monotonic()
    data = load_city(landmarks, tsv)
    task = CityTask(data, load_environment(str(landmarks)))
    train, dev = split_by_trajectory(data.examples, DEV_FRACTION, DEV_SEED)
    return fit_and_save(Trainer(task, train, dev, config, model_config), out, started, resume)


def fit_and_save(trainer: Trainer, out: Path, started: float, resume: bool) -> dict:
    """Continue from OUT/checkpoint.pt if asked, train, keep the best epoch on dev, write the
    model to `out`; returns the best dev figures."""
    if resume and (out / CHECKPOINT_FILE).is_file():
        trainer.load_checkpoint(out)
        started -= 60.0 * trainer.history[-1]["minutes"] if trainer.history else 0.0
    best = trainer.fit(out, started)
    trainer.save_model(out, time.monotonic() - started)
    return best


def run_training(program: str, out: Path, train: Callable[[], dict]) -> int:
    """A training command's ending: run it, one error line (exit 2) for bad data or files,
    else the output folder and the kept epoch's dev scores as one JSON line."""
    try:
        best = train()
    except (ValueError, OSError, WorkerError) as exc:
        print(f"{program}: {exc}", file=sys.stderr)
        return 2
    print(json.dumps({"out": str(out), "dev": best}))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ltl-train", description=__doc__.splitlines()[0])
    ap.add_argument("--landmarks", type=Path, help="landmarks.json of the city")
    ap.add_argument("--tsv", type=Path, help="train.tsv (paths.json beside it)")
    ap.add_argument("--sail", type=Path, metavar="SAIL_DIR",
                    help="train a SAIL fold instead: the maps of SAIL_DIR but --test-map")
    ap.add_argument("--test-map", help="with --sail: the map the fold holds out (grid, jelly, l)")
    ap.add_argument("--out", type=Path, required=True, help="model directory to write")
    ap.add_argument("--seed", type=int, default=TrainConfig.seed)
    ap.add_argument("--epochs", type=int, help=f"default {TrainConfig.epochs} (SAIL: "
                                               "sail.SAIL_TRAINING)")
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    ap.add_argument("--signals", default=",".join(DEFAULT_SIGNALS),
                    help=f"comma-separated weak signals (of {', '.join(SIGNALS)})")
    ap.add_argument("--beta", type=float,
                    help="1 = maximum marginal likelihood, 0 = uniform meritocratic")
    ap.add_argument("--epsilon", type=float)
    ap.add_argument("--no-memory", action="store_true", help="forget rewarded formulas")
    ap.add_argument("--max-minutes", type=float)
    ap.add_argument("--word-dropout", type=float,
                    help="share of words read as the unknown word in training (default 0)")
    ap.add_argument("--rename", type=float,
                    help="with --sail: share of sentences read with their map's floors, walls "
                         "and items consistently renamed (sail.Renaming; default "
                         "sail.SAIL_TRAINING's)")
    args = ap.parse_args(argv)
    if args.sail is None and (args.landmarks is None or args.tsv is None):
        ap.error("give --landmarks and --tsv, or --sail SAIL_DIR --test-map MAP")
    if args.sail is not None and (args.test_map is None or args.landmarks or args.tsv):
        ap.error("--sail takes --test-map MAP (and no --landmarks/--tsv)")
    if args.rename is not None and (args.sail is None or not 0.0 <= args.rename <= 1.0):
        ap.error("--rename takes a share from 0 to 1, and --sail")
    if args.sail is not None:
        from ltl_parser_node.sail import SAIL_TRAINING as base, train_fold
    else:
        base = TrainConfig()
    given = {"epochs": args.epochs, "beta": args.beta, "epsilon": args.epsilon,
             "max_minutes": args.max_minutes, "word_dropout": args.word_dropout,
             "rename": args.rename}
    config = replace(base, seed=args.seed, memory=not args.no_memory,
                     signals=tuple(s for s in args.signals.split(",") if s) if args.sail is None
                     else base.signals, **{k: v for k, v in given.items() if v is not None})
    if args.sail is not None:
        return run_training("ltl-train", args.out, lambda: train_fold(
            args.sail, args.test_map, args.out, config, resume=args.resume))
    return run_training("ltl-train", args.out, lambda: train_city(
        args.landmarks, args.tsv, args.out, config, resume=args.resume))


if __name__ == "__main__":
    sys.exit(main())
