"""ltl-average: a model soup, the parameter-by-parameter mean of fine-tunes of one parser.

    ltl-average --out DIR RUN [RUN ...] [--weights W,W,...]
    ltl-average --out DIR --greedy --data CITIES --dev-patterns PATTERNS RUN [RUN ...]

Fine-tunes of one initialisation (e.g. every ``ltl-train-general --init models/helsinki`` run)
stay in one basin of the loss, so their weighted mean is itself a good parser that often keeps
each one's strengths, at no extra cost per parse (Wortsman et al. 2022, "Model soups"). The runs
must have the same configuration, vocabulary and purpose (`model.TRAINED_FOR`); anything else
is refused. The soup is written as a normal model folder, and its metrics.json says which runs
were averaged with what weights.

``--greedy`` builds the paper's greedy soup on a dev set no run was selected or trained on: the
runs sorted by their own dev score, each added (uniform weights) only if the soup's dev score
does not drop. The dev score is model selection's (`train_general.DevSet`): the mean of the
``--data`` cities' dev goal accuracy and the share of pattern instructions whose top parse fits
all their trajectories: ``--dev-patterns`` scores every instruction of a folder (a fresh
``ltl-annotate --patterns`` sample), ``--trainer-patterns`` with ``--max-patterns`` the dev share
``ltl-train-general`` held out of the same arguments. Given a dev set without ``--greedy``, the
soup of all the runs is scored and its scores written too.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Callable, Sequence

import torch

from ltl_parser_node.annotate import read_patterns
from ltl_parser_node.model import TRAINED_FOR, SemanticParser, member_dirs
from ltl_parser_node.train import METRICS_FILE
from ltl_parser_node.train_general import DevSet, load_cities, split_patterns


def load_run(directory: Path) -> SemanticParser:
    """One run's parser (`SemanticParser.load`); an ensemble folder is refused, since only
    its first member would be averaged."""
    if len(member_dirs(directory)) > 1:
        raise ValueError(f"{directory} is an ensemble (member-<k> folders): average its members "
                         "as runs of their own")
    return SemanticParser.load(directory)


def check_compatible(parsers: Sequence[SemanticParser], names: Sequence[str]) -> None:
    """ValueError unless every parser has the first one's configuration, vocabulary and
    purpose: only then do their parameters mean the same thing, name by name."""
    first = parsers[0]
    vocab = first.vocab.to_json()
    for parser, name in zip(parsers[1:], names[1:]):
        if asdict(parser.config) != asdict(first.config):
            differ = sorted(k for k, v in asdict(parser.config).items()
                            if asdict(first.config)[k] != v)
            raise ValueError(f"{name}: its configuration differs from {names[0]}'s "
                             f"({', '.join(differ)}); only fine-tunes of one parser average")
        other = parser.vocab.to_json()
        if other != vocab:
            differ = sorted(k for k in vocab.keys() | other.keys() if vocab.get(k) != other.get(k))
            raise ValueError(f"{name}: its vocabulary differs from {names[0]}'s "
                             f"({', '.join(differ)}); only fine-tunes of one parser average")
        for key in TRAINED_FOR:
            if parser.info.get(key) != first.info.get(key):
                raise ValueError(f"{name}: it was trained for {key} {parser.info.get(key)!r}, "
                                 f"{names[0]} for {first.info.get(key)!r}")


def merged_info(parsers: Sequence[SemanticParser]) -> dict:
    """What the soup's config.json says it was trained for: the entries all runs agree on, and
    for a list entry they differ in (the cities each was trained on) the union, in order."""
    info = {}
    for key, value in parsers[0].info.items():
        values = [p.info.get(key) for p in parsers]
        if all(v == value for v in values):
            info[key] = value
        elif all(isinstance(v, list) for v in values):
            info[key] = list(dict.fromkeys(item for v in values for item in v))
    return info


def average(parsers: Sequence[SemanticParser], weights: Sequence[float] | None = None,
            names: Sequence[str] | None = None) -> SemanticParser:
    """The parser whose every parameter is the weighted mean of the parsers' (weights
    positive, normalised to sum 1; uniform by default), its info `merged_info`."""
    if not parsers:
        raise ValueError("nothing to average: give at least one run")
    names = list(names or (f"run {k}" for k in range(len(parsers))))
    weights = [1.0] * len(parsers) if weights is None else [float(w) for w in weights]
    if len(weights) != len(parsers) or not all(w > 0 for w in weights):
        raise ValueError(f"need one positive weight per run ({len(parsers)}), got {weights}")
    check_compatible(parsers, names)
    total = sum(weights)
    states = [p.network.state_dict() for p in parsers]
    mean = {}
    for key, first in states[0].items():
        if first.is_floating_point():
            acc = sum(w / total * s[key].double() for w, s in zip(weights, states))
            mean[key] = acc.to(first.dtype)
        elif any(not torch.equal(s[key], first) for s in states[1:]):
            raise ValueError(f"tensor {key!r} is not a float and differs between runs")
        else:
            mean[key] = first.clone()
    soup = SemanticParser(parsers[0].vocab, parsers[0].config, info=merged_info(parsers))
    soup.network.load_state_dict(mean)
    soup.network.eval()
    return soup


def greedy_soup(runs: Sequence[tuple[str, SemanticParser]],
                score: Callable[[SemanticParser], dict]) -> tuple[list[str], list[dict]]:
    """Wortsman et al.'s greedy soup: the runs by their own dev score, best first, each kept
    in the (uniform) soup only if the soup's score does not drop. Returns the names kept and
    the log ({"run", "alone": its scores, "soup": the soup's with it, "kept"})."""
    alone = {}
    for name, parser in runs:
        alone[name] = score(parser)
        print(f"ltl-average: {name} alone: dev score {alone[name]['score']:.4f}",
              file=sys.stderr, flush=True)
    order = sorted(runs, key=lambda r: alone[r[0]]["score"], reverse=True)
    kept = [order[0]]
    best = alone[order[0][0]]
    log = [{"run": order[0][0], "alone": alone[order[0][0]], "soup": best, "kept": True}]
    for name, parser in order[1:]:
        trial = score(average([p for _, p in kept] + [parser]))
        added = trial["score"] >= best["score"]
        if added:
            kept.append((name, parser))
            best = trial
        log.append({"run": name, "alone": alone[name], "soup": trial, "kept": added})
        print(f"ltl-average: soup + {name}: dev score {trial['score']:.4f} "
              f"({'kept' if added else 'left out'})", file=sys.stderr, flush=True)
    return [name for name, _ in kept], log


def dev_set(args: argparse.Namespace) -> DevSet | None:
    """The dev set the arguments name, or None."""
    cities, _, city_dev = load_cities(args.data) if args.data else ([], [], [])
    if args.dev_patterns and args.trainer_patterns:
        raise ValueError("give --dev-patterns or --trainer-patterns, not both")
    maps, patterns = {}, []
    if args.dev_patterns:
        maps, patterns = read_patterns(args.dev_patterns)
    elif args.trainer_patterns:
        maps, examples = read_patterns(args.trainer_patterns)
        patterns = split_patterns(examples, args.max_patterns)[1]
    if not cities and not patterns:
        return None
    return DevSet(cities, city_dev, patterns, {m.name: m.table() for m in maps.values()})


def run(args: argparse.Namespace) -> dict:
    names = [str(r) for r in args.runs]
    parsers = [load_run(r) for r in args.runs]
    dev = dev_set(args)
    if args.greedy and dev is None:
        raise ValueError("--greedy needs a dev set: --data and/or --dev-patterns "
                         "(or --trainer-patterns)")
    if args.greedy and args.weights:
        raise ValueError("--greedy chooses the runs and weighs them uniformly: no --weights")
    check_compatible(parsers, names)
    weights = ([float(w) for w in args.weights.split(",")] if args.weights
               else [1.0] * len(parsers))
    metrics: dict = {"soup": "greedy" if args.greedy else "weighted" if args.weights
                     else "uniform"}
    if args.greedy:
        by_name = dict(zip(names, parsers))
        names, metrics["greedy"] = greedy_soup(list(by_name.items()),
                                               lambda parser: dev.scores(parser, args.beam))
        parsers, weights = [by_name[n] for n in names], [1.0] * len(names)
    soup = average(parsers, weights, names)
    metrics["averaged"] = [{"run": n, "weight": round(w / sum(weights), 6)}
                           for n, w in zip(names, weights)]
    if dev is not None:
        metrics["dev"] = ([e["soup"] for e in metrics["greedy"] if e["kept"]][-1] if args.greedy
                          else dev.scores(soup, args.beam))
        metrics["dev_beam"] = args.beam
    soup.save(args.out)
    (args.out / METRICS_FILE).write_text(json.dumps(metrics, indent=1) + "\n")
    return metrics


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ltl-average", description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+", help="model folders of the runs to average")
    ap.add_argument("--out", type=Path, required=True, help="model directory to write")
    ap.add_argument("--weights", help="comma-separated positive weights, one per run "
                                      "(normalised; default uniform)")
    ap.add_argument("--greedy", action="store_true",
                    help="greedy soup: add runs, best dev score first, while it does not drop")
    ap.add_argument("--data", type=Path, help="dev cities: a folder of city folders (their "
                                              "dev split)")
    ap.add_argument("--dev-patterns", type=Path,
                    help="dev pattern instructions: every one of this ltl-annotate --patterns "
                         "folder")
    ap.add_argument("--trainer-patterns", type=Path,
                    help="dev pattern instructions: the share ltl-train-general held out of "
                         "this folder (with --max-patterns as it was given)")
    ap.add_argument("--max-patterns", type=int, help="with --trainer-patterns")
    ap.add_argument("--beam", type=int, default=12,
                    help="beam of the dev score (ltl-train-general's --beam; default 12)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        metrics = run(args)
    except (ValueError, OSError) as exc:
        print(f"ltl-average: {exc}", file=sys.stderr)
        return 2
    print(json.dumps({"out": str(args.out), "averaged": metrics["averaged"],
                      "dev": metrics.get("dev")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
