"""``ltl-eval``: the paper's benchmark (Table IV) for any parser, on any file in the paper's format.

    ltl-eval --landmarks FILE --tsv FILE (--model DIR | --baseline) [--json OUT]
             [--split {all,train,dev}] [--fallback] [--rows]
    ltl-eval --all DATA_DIR (--model MODELS_DIR | --baseline) [--json OUT] [--split ...]
    ltl-eval --all DATA_DIR --model LOO_DIR --leave-one-out [--compare MODELS_DIR] --split dev
    ltl-eval --patterns CSV --env ENV [--model DIR] [--json OUT [--rows]]
    ltl-eval --sail SAIL_DIR --model MODELS_DIR [--json OUT] [--split dev] [--unnamed-kinds K..]
             (Tables II and III on the test maps, or on the folds' dev paragraphs: ``sail``)

``--last-mention`` in place of a model scores the untrained reference that takes the landmark
named last as the goal: the floor any trained parser should clear.

Each row: parse the utterance, plan the best candidate with ``ltl_planner_node.planner.plan``
from the cell of the trajectory's first landmark, and score the plan's landmark sequence against
the trajectory's (``metrics``). A parse or plan failure scores as wrong and is counted, never
skipped. By default only the top candidate is planned, as the running system does (the parser node
publishes its best formula); with ``--fallback`` a row whose best candidate cannot be planned takes
the next candidate of the n-best that can. ``--split dev`` scores only the fixed development split
of ``data.split_by_trajectory``, which is how dev numbers are reported without copying data.
``--all`` runs every city folder of DATA_DIR (with ``--model``, the model MODELS_DIR/<city>, or
when ``--model`` is itself a model, such as models/general, that one model for every city) and
prints the figures in the shape of the paper's Table IV beside the paper's own.
``--leave-one-out`` reads LOO_DIR/<city> as a general parser trained without that city and
prints each city's figure beside its own model's (``--compare``, default models/).
``--patterns`` scores lifted pattern phrasings by LTLf equivalence per pattern type
(`pattern_eval`). ``--rows`` adds
each row's outcome to the JSON.

Beside the scores, ``goal named`` is the share of rows whose goal landmark the instruction names
(found by the parsers' own `text.LandmarkMatcher`): a parser that grounds named landmarks can
only beat it by guessing, so it bounds goal accuracy on the rows at hand. Some cities' rows
often end at a landmark the text never names (its label hidden under a neighbour a few metres
away, or text such as "go to the right then to the left").
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import torch
from ltl_planner_node.planner import PlanningError, plan
from osm_map_server.environment import Environment, MapError, load_environment
from osm_map_server.locations import FolderNotFound

from ltl_parser_node import locations
from ltl_parser_node.data import CityData, Example, load_city, split_by_trajectory
from ltl_parser_node.metrics import RowScore, score_row, summarize
from ltl_parser_node.text import LandmarkMatcher, words
from ltl_parser_node.weights import read_model_json

if TYPE_CHECKING:
    from ltl_parser_node.interfaces import Parser


SPLITS = ("all", "train", "dev")

# The paper's Table IV (goal-state accuracy, %, on its held-out test set), in its column order.
PAPER_CITIES = ("austin", "ann-arbor", "atlanta", "baltimore", "berkeley", "boston",
                "cambridge", "new-haven", "philadelphia", "providence")
PAPER_TABLE_IV = {
    "model": {"accuracy": (89.4, 84.3, 77.6, 74.5, 80.3, 69.8, 68.8, 88.5, 89.9, 76.6),
              "average": 80.0, "edit_distance": 1.69},
    "baseline": {"accuracy": (66.7, 78.4, 74.9, 68.3, 70.3, 60.3, 52.3, 76.5, 63.5, 74.0),
                 "average": 68.5, "edit_distance": 3.28},
}


class EvaluationError(ValueError):
    """Bad input to the evaluation (missing model, landmarks the map lacks); one clear message."""


# --------------------------------------------------------------------------- parsers and maps

def load_any_parser(model_dir: Path) -> Parser:
    """The parser saved in ``model_dir``, by config.json "kind" ("seq2seq", with its ensemble
    members if it has any, or "baseline")."""
    config_path = Path(model_dir) / "config.json"
    try:
        config = read_model_json(config_path)
    except ValueError as exc:
        raise EvaluationError(f"no readable model config {config_path}: {exc}") from exc
    kind = config.get("kind") if isinstance(config, dict) else None
    if kind == "seq2seq":
        from ltl_parser_node.model import load_seq2seq
        return load_seq2seq(Path(model_dir))
    if kind == "baseline":
        from ltl_parser_node.baseline import BaselineParser
        return BaselineParser.load(Path(model_dir))
    raise EvaluationError(f"{config_path}: unknown model kind {kind!r} "
                          "(expected 'seq2seq' or 'baseline')")


def baseline_dir(city: str, models_dir: Path | None = None) -> Path:
    """Where the city's baseline lives: <models>/<city>/baseline, <models> being models_dir,
    else the models folder locations.models_dir() finds (source tree, install or env var)."""
    try:
        return Path(models_dir or locations.models_dir()) / city / "baseline"
    except FolderNotFound as exc:
        raise EvaluationError(f"no baseline for city {city!r}: {exc}") from None


@lru_cache(maxsize=32)
def _environment(resolved_path: str) -> Environment:
    return load_environment(resolved_path)


def city_environment(landmarks_path: Path) -> Environment:
    """The map of a landmarks.json, built once per process (the map is read-only once built)."""
    try:
        return _environment(str(Path(landmarks_path).resolve()))
    except MapError as exc:
        raise EvaluationError(f"cannot build the map of {landmarks_path}: {exc}") from exc


# --------------------------------------------------------------------------- scoring

def _start_cells(city: CityData, examples: Sequence[Example], env: Environment) -> dict[int, int]:
    """Landmark id -> its cell in the map, checking every id the examples use is on the map."""
    cells = {lm.source_id: lm.cell for lm in env.landmarks if lm.source_id is not None}
    missing = sorted({i for ex in examples for i in ex.trajectory} - set(cells))
    if missing:
        names = city.names_by_id
        raise EvaluationError(f"the map {env.name!r} lacks landmark(s) "
                              + ", ".join(f"{i} ({names.get(i, '?')})" for i in missing))
    return cells


@dataclass(frozen=True)
class Outcome:
    """What happened to one row: the planned candidate (rank in the n-best) or the error."""

    postfix: str | None
    rank: int | None
    landmarks: list[str] | None
    error: str | None  # "parse: ..." or "plan: ..." when the row failed


def landmark_matcher(env: Environment) -> LandmarkMatcher:
    """The matcher of a map's landmark names and aliases, as the parsers read them."""
    return LandmarkMatcher.from_landmarks((lm.proposition, [lm.name, *lm.aliases])
                                          for lm in env.landmarks)


def for_environment(parser: Parser, env: Environment) -> Parser:
    """The parser reading this map's landmark names: a general parser is grounded to them, a
    city parser (or the baseline) reads its own."""
    bind = getattr(parser, "with_landmarks", None)
    return bind({lm.proposition: [lm.name, *lm.aliases] for lm in env.landmarks}) if bind \
        else parser


def goal_named(env: Environment, examples: Sequence[Example]) -> list[bool]:
    """Per row, whether the instruction names the trajectory's goal landmark."""
    matcher = landmark_matcher(env)
    goal = {lm.source_id: lm.proposition for lm in env.landmarks}
    return [goal[ex.trajectory[-1]] in {m.proposition for m in matcher.find(words(ex.utterance))}
            for ex in examples]


class _Planner:
    """Plans on one map, remembering each (postfix, start) answer: rows repeat them a lot."""

    def __init__(self, env: Environment):
        self.env = env
        self.answers: dict[tuple[str, int], list[str] | PlanningError] = {}

    def landmarks(self, postfix: str, start: int) -> list[str] | PlanningError:
        key = (postfix, start)
        if key not in self.answers:
            try:
                self.answers[key] = plan(self.env.graph, postfix, start).landmarks
            except PlanningError as exc:
                self.answers[key] = exc
        return self.answers[key]


def _outcome(parser, utterance: str, start: int, planner: _Planner, fallback: bool) -> Outcome:
    try:
        candidates = list(parser.parse(utterance))
    except Exception as exc:  # any parser error is that row's failure, never the run's end
        return Outcome(None, None, None, f"parse: {exc}")
    if not candidates:
        return Outcome(None, None, None, "parse: no candidate")
    first_error = None
    for rank, candidate in enumerate(candidates if fallback else candidates[:1]):
        result = planner.landmarks(candidate.postfix, start)
        if not isinstance(result, PlanningError):
            return Outcome(candidate.postfix, rank, result, None)
        first_error = first_error or f"plan: {result}"
    return Outcome(candidates[0].postfix, None, None, first_error)


def evaluate(parser: Parser, city_data: CityData, examples: Sequence[Example], env: Environment, *,
             fallback: bool = False, rows: bool = False) -> dict:
    """Score ``parser`` on ``examples`` of a city whose map is ``env``.

    Returns the ``metrics.summarize`` keys plus ``parse_failures``, ``plan_failures``,
    ``fallbacks`` (rows planned from a later candidate; 0 unless ``fallback``), ``goal_named``
    (the share of rows whose text names the goal) and ``seconds``; with ``rows``, also ``rows``:
    per row the utterance, true and planned landmarks, the planned postfix, whether the goal was
    right and named, and the error.
    """
    started = time.perf_counter()
    parser = for_environment(parser, env)
    cells = _start_cells(city_data, examples, env)
    names = city_data.names_by_id
    planner = _Planner(env)
    named = goal_named(env, examples)
    scores: list[RowScore] = []
    outcomes: list[Outcome] = []
    for ex in examples:
        outcome = _outcome(parser, ex.utterance, cells[ex.trajectory[0]], planner, fallback)
        outcomes.append(outcome)
        scores.append(score_row(outcome.landmarks, [names[i] for i in ex.trajectory]))
    result = {**summarize(scores),
              "parse_failures": sum(o.error is not None and o.error.startswith("parse")
                                    for o in outcomes),
              "plan_failures": sum(o.error is not None and o.error.startswith("plan")
                                   for o in outcomes),
              "fallbacks": sum(bool(o.rank) for o in outcomes),
              "goal_named": sum(named) / len(named) if named else 0.0,
              "seconds": round(time.perf_counter() - started, 3)}
    if rows:
        result["rows"] = [{"utterance": ex.utterance, "path_key": ex.path_key,
                           "truth": [names[i] for i in ex.trajectory],
                           "predicted": o.landmarks, "postfix": o.postfix,
                           "goal_correct": sc.goal_correct, "goal_named": n, "error": o.error}
                          for ex, o, sc, n in zip(examples, outcomes, scores, named)]
    return result


def select_split(examples: list[Example], split: str) -> list[Example]:
    """All rows, or the train or dev part of the fixed split by trajectory."""
    if split not in SPLITS:
        raise EvaluationError(f"split must be one of {SPLITS}, got {split!r}")
    if split == "all":
        return list(examples)
    train, dev = split_by_trajectory(examples)
    return train if split == "train" else dev


LAST_MENTION = "last-mention"
"""The ``model`` value that asks for the untrained reference ``baseline.LastMentionParser``."""


def _city_parser(city: CityData, model: Path | str | None, models_dir: Path | None):
    """(parser, where it came from): the model folder, the city's baseline, or the reference."""
    if model == LAST_MENTION:
        from ltl_parser_node.baseline import LastMentionParser
        return LastMentionParser(city.landmarks), LAST_MENTION
    model_dir = Path(model) if model is not None else baseline_dir(city.city, models_dir)
    if model is None and not (model_dir / "config.json").is_file():
        raise EvaluationError(f"no baseline for city {city.city!r} at {model_dir}; train it "
                              f"with: ltl-baseline --landmarks {city.landmarks_path} --tsv "
                              f"TSV --out {model_dir}")
    if not (model_dir / "config.json").is_file():
        raise EvaluationError(f"no model at {model_dir} (no config.json there)")
    try:
        return load_any_parser(model_dir), str(model_dir)
    except (ValueError, RuntimeError) as exc:  # RuntimeError: weights that do not fit
        raise EvaluationError(f"cannot load the model {model_dir}: {exc}") from exc


def evaluate_files(landmarks: Path, tsv: Path, model: Path | str | None, *,
                   split: str = "all", fallback: bool = False, rows: bool = False,
                   models_dir: Path | None = None) -> dict:
    """Load a city's files and its parser, and score it. ``model``: a model folder, None for
    the city's baseline, or LAST_MENTION for the untrained reference."""
    try:
        city = load_city(landmarks, tsv)
    except ValueError as exc:
        raise EvaluationError(str(exc)) from exc
    parser, source = _city_parser(city, model, models_dir)
    env = city_environment(landmarks)
    result = evaluate(parser, city, select_split(city.examples, split), env, fallback=fallback,
                      rows=rows)
    return {"city": city.city, "split": split, "model": source,
            "kind": type(parser).__name__, "malformed": city.malformed, "fallback": fallback,
            **result}


# --------------------------------------------------------------------------- reports

def format_city(result: dict) -> str:
    """One city's figures as a small table."""
    rows = [("rows", f"{result['n']}"),
            ("goal-state accuracy", f"{100 * result['goal_accuracy']:.1f} %"),
            ("goal named in the text", f"{100 * result['goal_named']:.1f} %"),
            ("edit distance", f"{result['edit_distance']:.2f}"),
            ("landmark precision", f"{result['precision']:.3f}"),
            ("landmark recall", f"{result['recall']:.3f}"),
            ("failures (parse/plan)", f"{result['failures']} ({result['parse_failures']}/"
                                      f"{result['plan_failures']})"),
            ("n-best fallbacks", f"{result['fallbacks']}" if result["fallback"] else "off"),
            ("malformed TSV lines", f"{result['malformed']}"),
            ("seconds", f"{result['seconds']:.2f}")]
    head = f"{result['city']} ({result['split']} rows, {result['kind']} {result['model']})"
    return "\n".join([head, *(f"  {k:<22} {v}" for k, v in rows)])


def _city_label(city: str) -> str:
    return " ".join(part.capitalize() for part in city.split("-"))


def average(results: dict[str, dict]) -> dict:
    """Mean over the cities that were scored (the paper's Avg): accuracy, edit distance and the
    share of goals named."""
    scored = [r for r in results.values() if "error" not in r]
    keys = ("goal_accuracy", "edit_distance", "goal_named")
    return {"cities": len(scored),
            **{k: sum(r[k] for r in scored) / len(scored) if scored else 0.0 for k in keys}}


def format_table_iv(results: dict[str, dict], label: str) -> str:
    """Goal-state accuracy per city, average and edit distance, beside the paper's rows.

    A city that could not be scored shows '-' and is left out of our average."""
    cities = [c for c in PAPER_CITIES if c in results] + sorted(set(results) - set(PAPER_CITIES))
    width = max(7, *(len(_city_label(c)) for c in cities))
    header = f"{'':<20}" + "".join(f"{_city_label(c):>{width + 1}}" for c in cities)
    header += f"{'Avg':>7}{'ED':>6}"
    mean = average(results)
    ours = "".join(f"{'-':>{width + 1}}" if "error" in results[c]
                   else f"{100 * results[c]['goal_accuracy']:>{width + 1}.1f}" for c in cities)
    named = "".join(f"{'-':>{width + 1}}" if "error" in results[c]
                    else f"{100 * results[c]['goal_named']:>{width + 1}.1f}" for c in cities)
    lines = [header, f"{'ours: ' + label:<20}{ours}"
             f"{100 * mean['goal_accuracy']:>7.1f}{mean['edit_distance']:>6.2f}",
             f"{'goal named in text':<20}{named}{100 * mean['goal_named']:>7.1f}"]
    if mean["cities"] < len(cities):
        lines[1] += f"  (over the {mean['cities']} scored of {len(cities)} cities)"
    for kind, paper in PAPER_TABLE_IV.items():
        by_city = dict(zip(PAPER_CITIES, paper["accuracy"]))
        lines.append(f"{'paper: ' + kind:<20}"
                     + "".join(f"{by_city[c]:>{width + 1}.1f}" if c in by_city
                               else f"{'-':>{width + 1}}" for c in cities)
                     + f"{paper['average']:>7.1f}{paper['edit_distance']:>6.2f}")
    return "\n".join(lines)


def format_details(results: dict[str, dict]) -> str:
    """One line per city: rows, accuracy, goals named, edit distance, precision, recall,
    failures, time."""
    lines = [f"{'city':<14}{'rows':>6}{'goal %':>8}{'named':>7}{'ED':>6}{'prec':>7}{'recall':>7}"
             f"{'fail':>6}{'fallb':>6}{'sec':>7}"]
    for city, r in results.items():
        if "error" in r:
            lines.append(f"{city:<14}  not scored: {r['error']}")
            continue
        lines.append(f"{city:<14}{r['n']:>6}{100 * r['goal_accuracy']:>8.1f}"
                     f"{100 * r['goal_named']:>7.1f}{r['edit_distance']:>6.2f}"
                     f"{r['precision']:>7.3f}{r['recall']:>7.3f}"
                     f"{r['failures']:>6}{r['fallbacks'] if r['fallback'] else '-':>6}"
                     f"{r['seconds']:>7.2f}")
    return "\n".join(lines)


def city_dirs(data_dir: Path) -> list[Path]:
    """City folders of a data directory: those holding landmarks.json and train.tsv."""
    found = sorted(d for d in Path(data_dir).iterdir()
                   if (d / "landmarks.json").is_file() and (d / "train.tsv").is_file())
    if not found:
        raise EvaluationError(f"{data_dir} has no city folder with landmarks.json and train.tsv")
    return found


def evaluate_all(data_dir: Path, model_root: Path | str | None, *, split: str,
                 fallback: bool, rows: bool = False) -> dict[str, dict]:
    """Every city of ``data_dir``: its baseline (``model_root`` None), model_root/<city>,
    model_root itself when it is one model (a general parser), or the LAST_MENTION reference;
    a city that cannot be scored (say, no model) gets {"city", "error"} instead."""
    results = {}
    one_model = model_root not in (None, LAST_MENTION) and (Path(model_root) /
                                                             "config.json").is_file()
    for directory in city_dirs(data_dir):
        model = (model_root if model_root in (None, LAST_MENTION) or one_model
                 else Path(model_root) / directory.name)
        try:
            result = evaluate_files(directory / "landmarks.json", directory / "train.tsv",
                                    model, split=split, fallback=fallback, rows=rows)
        except EvaluationError as exc:  # one city's missing model must not hide the others
            results[directory.name] = {"city": directory.name, "error": str(exc)}
            continue
        results[directory.name] = result
    return results


def format_leave_one_out(held_out: dict[str, dict], own: dict[str, dict]) -> str:
    """Each city scored by the general parser trained without it, beside its own model."""
    lines = [f"{'city':<14}{'held out':>10}{'own model':>11}{'diff':>7}"]
    for city, r in held_out.items():
        mine = own.get(city, {})
        if "error" in r or "error" in mine:
            lines.append(f"{city:<14}  not scored: {r.get('error') or mine.get('error')}")
            continue
        a, b = 100 * r["goal_accuracy"], 100 * mine["goal_accuracy"]
        lines.append(f"{city:<14}{a:>10.1f}{b:>11.1f}{a - b:>+7.1f}")
    mean_held, mean_own = average(held_out), average(own)
    lines.append(f"{'average':<14}{100 * mean_held['goal_accuracy']:>10.1f}"
                 f"{100 * mean_own['goal_accuracy']:>11.1f}"
                 f"{100 * (mean_held['goal_accuracy'] - mean_own['goal_accuracy']):>+7.1f}")
    return "\n".join(lines)


def run_patterns(csv_path: Path, environment: str, model: Path | None,
                 rows: bool = False) -> dict:
    """``ltl-eval --patterns``: the environment's parser (models/<env> else models/general)
    on the CSV's lifted phrasings, scored by LTLf equivalence; with rows, each row lifted in
    the payload and the commonest wrong readings per type printed."""
    from osm_map_server.environment import load_environment
    from ltl_parser_node.interfaces import InstructionService, model_dir_for
    from ltl_parser_node.pattern_eval import (evaluate_patterns, format_patterns, read_rows,
                                              tabulate_shapes)
    try:
        env = load_environment(environment)
        pattern_rows = read_rows(csv_path)
    except (MapError, ValueError) as exc:
        raise EvaluationError(str(exc)) from exc
    model_dir = model if model is not None else model_dir_for(env.name)
    service = InstructionService.load(model_dir, env)
    if service.load_error:
        raise EvaluationError(service.load_error)
    result = evaluate_patterns(service, pattern_rows, keep_rows=rows)
    print(format_patterns(result, f"{model_dir} on {env.name}"))
    if rows:
        print(tabulate_shapes(result["rows"]))
    return {"csv": str(csv_path), "environment": env.name, "model": str(model_dir), **result}


def _run(args: argparse.Namespace) -> dict:
    """The figures ``main`` asked for, printed, as the JSON payload."""
    if args.sail is not None:
        from ltl_parser_node.sail import PARAGRAPH_EXECUTION, SINGLE_EXECUTION, evaluate_sail, \
            format_tables
        kinds = {} if args.unnamed_kinds is None else {"unnamed_kinds": tuple(args.unnamed_kinds)}
        payload = evaluate_sail(args.sail, args.model,
                                split="dev" if args.split == "dev" else "test",
                                single=replace(SINGLE_EXECUTION, **kinds),
                                multi=replace(PARAGRAPH_EXECUTION, **kinds))
        print(format_tables(payload))
        return payload
    if args.patterns is not None:
        return run_patterns(args.patterns, args.env or "helsinki", args.model, args.rows)
    model = None if args.baseline else LAST_MENTION if args.last_mention else args.model
    if args.all is None:
        payload = evaluate_files(args.landmarks, args.tsv, model, split=args.split,
                                 fallback=args.fallback, rows=args.rows)
        print(format_city(payload))
        return payload
    cities = evaluate_all(args.all, model, split=args.split, fallback=args.fallback,
                          rows=args.rows)
    label = "baseline" if args.baseline else LAST_MENTION if args.last_mention else "model"
    print(format_details(cities))
    print(f"\nGoal-state accuracy (%), ours on the {args.split} rows of train.tsv, the "
          "paper's on its held-out test set (Table IV):")
    print(format_table_iv(cities, label))
    payload = {"split": args.split, "cities": cities, "average": average(cities),
               "paper_table_iv": PAPER_TABLE_IV}
    if args.leave_one_out:
        own = evaluate_all(args.all, args.compare or locations.models_dir(), split=args.split,
                           fallback=args.fallback)
        print("\nLeave one city out: each city by the general parser trained without it, "
              "beside its own model (goal-state accuracy, %):")
        print(format_leave_one_out(cities, own))
        payload["own_models"] = {c: {k: r.get(k) for k in ("goal_accuracy", "edit_distance",
                                                           "error")} for c, r in own.items()}
    return payload


def main(argv: Sequence[str] | None = None) -> int:
    ap = _argument_parser()
    args = ap.parse_args(argv)
    _check_arguments(ap, args)
    torch.set_num_threads(1)  # one row at a time: extra threads only contend (2 shared cores)
    try:
        payload = _run(args)
    except EvaluationError as exc:
        print(f"ltl-eval: {exc}", file=sys.stderr)
        return 2
    if args.json is not None:
        args.json.write_text(json.dumps(payload, indent=1) + "\n")
    return 0


def _argument_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ltl-eval", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--landmarks", type=Path, help="the city's landmarks.json")
    ap.add_argument("--tsv", type=Path, help="rows to score, in the paper's TSV format")
    ap.add_argument("--all", type=Path, metavar="DATA_DIR",
                    help="score every city folder of DATA_DIR (Table IV)")
    ap.add_argument("--patterns", type=Path, metavar="CSV",
                    help="lifted pattern phrasings (Lang2LTL's columns), scored by LTLf "
                         "equivalence on --env's landmarks")
    ap.add_argument("--env", help="with --patterns: the environment (default helsinki)")
    ap.add_argument("--leave-one-out", action="store_true",
                    help="with --all: MODEL/<city> is a general parser trained without city")
    ap.add_argument("--compare", type=Path,
                    help="with --leave-one-out: the folder of each city's own model (default: "
                         "the models folder)")
    which = ap.add_mutually_exclusive_group(required=False)
    which.add_argument("--model", type=Path, help="model folder (with --all: the folder "
                                                  "holding one model folder per city)")
    which.add_argument("--baseline", action="store_true",
                       help="the city's no-LTL baseline, models/<city>/baseline")
    which.add_argument("--last-mention", action="store_true",
                       help="untrained reference: the goal is the landmark named last")
    ap.add_argument("--sail", type=Path, metavar="SAIL_DIR",
                    help="the SAIL benchmark (Tables II and III, 3 folds): --model is the "
                         "folder holding sail-grid, sail-jelly, sail-l")
    ap.add_argument("--json", type=Path, metavar="OUT", help="write the figures as JSON")
    from ltl_parser_node.sail import NAMING_KINDS
    ap.add_argument("--unnamed-kinds", nargs="*", choices=NAMING_KINDS, metavar="KIND",
                    help="with --sail: what else a formula may name only as its sentence does, "
                         f"besides items and numbered positions ({', '.join(NAMING_KINDS)}; "
                         "none given: only those; default: the kept executions' own)")
    ap.add_argument("--split", choices=SPLITS, default="all",
                    help="all rows, or the train / dev part of the fixed split by trajectory "
                         "(with --sail: dev scores each fold on its training maps' dev "
                         "paragraphs instead of its test map)")
    ap.add_argument("--fallback", action="store_true",
                    help="when the best candidate cannot be planned, plan the next one")
    ap.add_argument("--rows", action="store_true",
                    help="put every row's prediction and error into the --json output (with "
                         "--patterns: each row's type, gold and top parse, lifted, and the "
                         "commonest wrong readings per type printed)")
    return ap


def _check_arguments(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """The combinations of options ltl-eval refuses (ap.error: usage and exit 2)."""
    if args.sail is not None and (args.model is None or args.all or args.landmarks or args.tsv
                                  or args.patterns or args.split == "train"):
        ap.error("--sail SAIL_DIR takes --model MODELS_DIR, --split dev (the folds' dev "
                 "paragraphs) and --unnamed-kinds only")
    if args.sail is None and args.unnamed_kinds is not None:
        ap.error("--unnamed-kinds is a SAIL execution setting: it takes --sail SAIL_DIR")
    if args.patterns is None and args.sail is None:
        if not (args.model or args.baseline or args.last_mention):
            ap.error("give --model, --baseline or --last-mention")
        if args.leave_one_out and (args.all is None or args.model is None):
            ap.error("--leave-one-out needs --all and --model")
        if args.all is None and (args.landmarks is None or args.tsv is None):
            ap.error("give --landmarks and --tsv, or --all DATA_DIR, --patterns CSV or "
                     "--sail SAIL_DIR")
        if args.all is not None and (args.landmarks or args.tsv):
            ap.error("--all replaces --landmarks/--tsv")


if __name__ == "__main__":
    sys.exit(main())
