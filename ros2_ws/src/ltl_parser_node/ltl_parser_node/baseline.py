"""The paper's no-LTL baseline (Section VII-c): an MLP from the instruction to its goal landmark.

The instruction becomes a bag of word uni- and bigrams (unknown words map to ``<unk>``; word
dropout during training teaches the network what an unknown word looks like). A two-layer MLP,
trained with cross-entropy on the last landmark of each training trajectory, scores every
landmark; the plan is then the shortest path from the start to the predicted goal, which is what
the candidate formula ``at_<goal> F`` asks the planner for. ``parse`` follows the parser protocol
(candidates best first), so the evaluation harness and the node treat it like any other parser.

``LastMentionParser`` is a reference without training: the goal is the landmark the instruction
names last (fuzzy name matching from ``text``). It shows how much of goal-state accuracy comes
from naming the goal at the end of the sentence.

Files in the model folder: ``model.safetensors`` (weights), ``config.json`` (``"kind":
"baseline"``, sizes, the landmark classes), ``vocab.json`` (the n-gram features),
``metrics.json`` (training figures and, under ``dev_eval``, the ``ltl-eval`` figures on the
fixed dev split).
"""
from __future__ import annotations

import argparse
import json
import random
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import torch
from safetensors.torch import save_file
from torch import nn

from ltl_parser_node.data import (DEV_FRACTION, DEV_SEED, CityData, Example, load_city,
                                  split_by_trajectory)
from ltl_parser_node.evaluate import EvaluationError, city_environment, evaluate
from ltl_parser_node.model import Candidate
from ltl_parser_node.text import LandmarkMatcher
from ltl_parser_node.weights import checked_sizes, load_network, read_model_json
from ltl_parser_node.text import words as text_words
from ltl_planner_node.ltl import proposition

KIND = "baseline"
BASELINE_LIMITS: dict[str, tuple[type, float, float]] = {"hidden": (int, 1, 4096),
                                                         "ngram_order": (int, 1, 8)}
"""The sizes a saved baseline's config.json must hold, checked before anything is built."""
UNK = "<unk>"
DEFAULT_NBEST = 5
_WORD = re.compile(r"[a-z0-9]+(?:'[a-z]+)?")


def words(utterance: str) -> list[str]:
    """Lower-case word tokens of an instruction."""
    return _WORD.findall(utterance.lower())


def ngrams(tokens: Sequence[str], order: int) -> list[str]:
    """All n-grams of the tokens for n = 1..order, as space-joined strings."""
    return [" ".join(tokens[i:i + n]) for n in range(1, order + 1)
            for i in range(len(tokens) - n + 1)]


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of the baseline (plain values, saved into config.json)."""

    ngram_order: int = 2
    min_count: int = 2
    hidden: int = 64
    dropout: float = 0.3
    word_dropout: float = 0.1
    epochs: int = 20
    batch_size: int = 32
    learning_rate: float = 3e-3
    weight_decay: float = 1e-4
    seed: int = 0


class GoalMLP(nn.Module):
    """Bag of n-grams -> hidden ReLU layer -> one logit per landmark."""

    def __init__(self, n_features: int, hidden: int, n_landmarks: int, dropout: float = 0.0):
        super().__init__()
        self.layers = nn.Sequential(nn.Linear(n_features, hidden), nn.ReLU(),
                                    nn.Dropout(dropout), nn.Linear(hidden, n_landmarks))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.layers(features)


class Featurizer:
    """Maps an instruction to a binary bag of known n-grams; unknown words become ``<unk>``."""

    def __init__(self, vocabulary: Sequence[str], order: int):
        self.vocabulary = list(vocabulary)
        self.order = order
        self.index = {feature: i for i, feature in enumerate(self.vocabulary)}
        self.known_words = {f for f in self.vocabulary if " " not in f}

    @classmethod
    def fit(cls, utterances: Sequence[str], order: int, min_count: int) -> "Featurizer":
        """Keep the n-grams seen at least ``min_count`` times (unigrams always), plus ``<unk>``."""
        counts: dict[str, int] = {}
        for utterance in utterances:
            for gram in set(ngrams(words(utterance), order)):
                counts[gram] = counts.get(gram, 0) + 1
        kept = sorted(g for g, c in counts.items() if c >= min_count or " " not in g)
        return cls([UNK, *kept], order)

    def tokens(self, utterance: str, word_dropout: float = 0.0,
               rng: random.Random | None = None) -> list[str]:
        """Words with unknown (or, in training, randomly dropped) ones replaced by ``<unk>``."""
        return [UNK if w not in self.known_words or (rng and rng.random() < word_dropout) else w
                for w in words(utterance)]

    def vector(self, tokens: Sequence[str]) -> torch.Tensor:
        """Binary feature vector of the tokens' n-grams; unknown n-grams are dropped."""
        x = torch.zeros(len(self.vocabulary))
        for gram in ngrams(tokens, self.order):
            i = self.index.get(gram)
            if i is not None:
                x[i] = 1.0
        return x

    def matrix(self, utterances: Sequence[str], word_dropout: float = 0.0,
               rng: random.Random | None = None) -> torch.Tensor:
        return torch.stack([self.vector(self.tokens(u, word_dropout, rng)) for u in utterances])


class BaselineParser:
    """The trained goal classifier behind the parser protocol: ``parse(utterance)``."""

    def __init__(self, model: GoalMLP, featurizer: Featurizer, landmarks: list[dict],
                 config: dict):
        self.model = model.eval()
        self.featurizer = featurizer
        self.landmarks = landmarks
        self.config = config

    @classmethod
    def load(cls, model_dir: Path) -> "BaselineParser":
        """Load a saved baseline (safetensors weights, JSON config and vocabulary)."""
        model_dir = Path(model_dir)
        try:
            config = read_model_json(model_dir / "config.json")
            kind = config.get("kind") if isinstance(config, dict) else None
            if kind != KIND:
                raise ValueError(f"config.json has kind {kind!r}, not {KIND!r}")
            checked_sizes({k: config.get(k) for k in BASELINE_LIMITS}, BASELINE_LIMITS,
                          str(model_dir / "config.json"))
            vocabulary = read_model_json(model_dir / "vocab.json")
            landmarks = config.get("landmarks")
            if not (isinstance(vocabulary, list) and all(isinstance(v, str) for v in vocabulary)
                    and isinstance(landmarks, list) and all(
                        isinstance(lm, dict) and isinstance(lm.get("proposition"), str)
                        for lm in landmarks)):
                raise ValueError("vocab.json must be a list of n-grams and config.json's "
                                 "landmarks a list of {proposition, ...}")
            model = load_network(lambda: GoalMLP(len(vocabulary), config["hidden"],
                                                 len(landmarks)),
                                 model_dir / "model.safetensors")
        except (ValueError, KeyError) as exc:
            raise ValueError(f"cannot load the baseline from {model_dir}: {exc}") from exc
        return cls(model, Featurizer(vocabulary, config["ngram_order"]), config["landmarks"],
                   config)

    def goal_log_probs(self, utterance: str) -> torch.Tensor:
        """Log-probability of each landmark being the goal of the instruction."""
        x = self.featurizer.vector(self.featurizer.tokens(utterance)).unsqueeze(0)
        with torch.no_grad():
            return torch.log_softmax(self.model(x), dim=-1)[0]

    def parse(self, utterance: str, beam: int = DEFAULT_NBEST) -> list[Candidate]:
        """The ``beam`` most likely goals as ``at_<goal> F`` candidates, best first."""
        if not utterance.strip():
            raise ValueError("empty instruction")
        if beam < 1:
            raise ValueError(f"beam must be at least 1, got {beam}")
        log_probs = self.goal_log_probs(utterance)
        top = torch.topk(log_probs, min(beam, len(self.landmarks)))
        return [Candidate(f"{self.landmarks[i]['proposition']} F", float(score))
                for score, i in zip(top.values.tolist(), top.indices.tolist())]


class LastMentionParser:
    """Reference parser: ``at_<landmark named last> F``, then the earlier-named ones."""

    def __init__(self, landmarks: Sequence[dict]):
        self.landmarks = [{"id": lm["id"], "name": lm["name"],
                           "proposition": proposition(lm["name"])} for lm in landmarks]
        self.matcher = LandmarkMatcher({lm["proposition"]: [lm["name"]] for lm in self.landmarks})

    def parse(self, utterance: str, beam: int = DEFAULT_NBEST) -> list[Candidate]:
        """Named landmarks from the last back, as goals; no candidate when none is named."""
        mentions = self.matcher.find(text_words(utterance))
        latest_first = list(dict.fromkeys(m.proposition for m in reversed(mentions)))
        return [Candidate(f"{prop} F", -float(rank)) for rank, prop in
                enumerate(latest_first[:beam])]


def _goal_classes(city: CityData) -> tuple[list[dict], dict[int, int]]:
    """Landmark classes in landmarks.json order and the id -> class index map."""
    classes = [{"id": lm["id"], "name": lm["name"], "proposition": proposition(lm["name"])}
               for lm in city.landmarks]
    return classes, {lm["id"]: i for i, lm in enumerate(classes)}


def _accuracy(model: GoalMLP, x: torch.Tensor, y: torch.Tensor) -> float:
    if len(y) == 0:
        return 0.0
    model.eval()
    with torch.no_grad():
        return float((model(x).argmax(dim=-1) == y).float().mean())


def train(city: CityData, train_examples: Sequence[Example], dev_examples: Sequence[Example],
          config: TrainConfig = TrainConfig()) -> tuple[BaselineParser, dict]:
    """Train the goal classifier on ``train_examples``; return the parser and its figures."""
    if not train_examples:
        raise ValueError("no training examples")
    torch.set_num_threads(1)
    torch.manual_seed(config.seed)
    rng = random.Random(config.seed)
    started = time.perf_counter()
    classes, class_of = _goal_classes(city)
    featurizer = Featurizer.fit([ex.utterance for ex in train_examples], config.ngram_order,
                                config.min_count)
    y_train = torch.tensor([class_of[ex.trajectory[-1]] for ex in train_examples])
    y_dev = torch.tensor([class_of[ex.trajectory[-1]] for ex in dev_examples], dtype=torch.long)
    x_train = featurizer.matrix([ex.utterance for ex in train_examples])
    x_dev = (featurizer.matrix([ex.utterance for ex in dev_examples]) if dev_examples
             else torch.zeros(0, len(featurizer.vocabulary)))
    model = GoalMLP(len(featurizer.vocabulary), config.hidden, len(classes), config.dropout)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.learning_rate,
                                 weight_decay=config.weight_decay)
    losses: list[float] = []
    for _ in range(config.epochs):
        model.train()
        x_epoch = featurizer.matrix([ex.utterance for ex in train_examples],
                                    config.word_dropout, rng)
        order = torch.randperm(len(train_examples))
        total = 0.0
        for start in range(0, len(order), config.batch_size):
            batch = order[start:start + config.batch_size]
            loss = nn.functional.cross_entropy(model(x_epoch[batch]), y_train[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(batch)
        losses.append(total / len(order))
    metrics = {"train_examples": len(train_examples), "dev_examples": len(dev_examples),
               "features": len(featurizer.vocabulary), "epochs": config.epochs,
               "first_epoch_loss": losses[0], "final_loss": losses[-1],
               "train_goal_accuracy": _accuracy(model, x_train, y_train),
               "dev_goal_accuracy": _accuracy(model, x_dev, y_dev),
               "chance_goal_accuracy": 1.0 / len(classes),
               "train_seconds": round(time.perf_counter() - started, 2)}
    saved = {"kind": KIND, "city": city.city, "map_name": city.map_name, "landmarks": classes,
             "hidden": config.hidden, "ngram_order": config.ngram_order,
             "training": vars(config) | {"dev_fraction": DEV_FRACTION, "split_seed": DEV_SEED}}
    return BaselineParser(model, featurizer, classes, saved), metrics


def save(parser: BaselineParser, metrics: dict, out: Path) -> None:
    """Write model.safetensors, config.json, vocab.json and metrics.json into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.contiguous() for k, v in parser.model.state_dict().items()}
    save_file(state, str(out / "model.safetensors"))
    (out / "config.json").write_text(json.dumps(parser.config, indent=1) + "\n")
    (out / "vocab.json").write_text(json.dumps(parser.featurizer.vocabulary) + "\n")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    """``ltl-baseline``: train the goal classifier on a city's train split and save it."""
    ap = argparse.ArgumentParser(prog="ltl-baseline", description=__doc__.split("\n")[0])
    ap.add_argument("--landmarks", type=Path, required=True, help="the city's landmarks.json")
    ap.add_argument("--tsv", type=Path, required=True, help="train.tsv in the paper's format")
    ap.add_argument("--out", type=Path, required=True, help="model folder to write")
    ap.add_argument("--seed", type=int, default=0, help="training seed (the dev split is fixed)")
    ap.add_argument("--epochs", type=int, default=TrainConfig.epochs)
    ap.add_argument("--hidden", type=int, default=TrainConfig.hidden)
    args = ap.parse_args(argv)
    if args.epochs < 1 or args.hidden < 1:
        ap.error("--epochs and --hidden must be positive")
    try:
        city = load_city(args.landmarks, args.tsv)
    except ValueError as exc:
        print(f"ltl-baseline: {exc}", file=sys.stderr)
        return 2
    train_examples, dev_examples = split_by_trajectory(city.examples)
    config = TrainConfig(epochs=args.epochs, hidden=args.hidden, seed=args.seed)
    parser, metrics = train(city, train_examples, dev_examples, config)
    try:
        metrics["dev_eval"] = evaluate(parser, city, dev_examples,
                                       city_environment(args.landmarks))
    except EvaluationError as exc:
        print(f"ltl-baseline: saved without a dev evaluation: {exc}", file=sys.stderr)
    save(parser, metrics, args.out)
    dev_eval = metrics.get("dev_eval")
    print(f"{city.city}: {metrics['train_examples']} train / {metrics['dev_examples']} dev rows, "
          f"{metrics['features']} features, loss {metrics['first_epoch_loss']:.3f} -> "
          f"{metrics['final_loss']:.3f}, goal classification train "
          f"{metrics['train_goal_accuracy']:.3f} dev {metrics['dev_goal_accuracy']:.3f}"
          + (f", planned dev goal-state accuracy {dev_eval['goal_accuracy']:.3f} edit distance "
             f"{dev_eval['edit_distance']:.2f}" if dev_eval else "")
          + f", {metrics['train_seconds']:.1f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
