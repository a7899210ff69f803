"""How well does /ltl/result "ambiguous" mark wrong top parses? Flag rate, precision and recall
for each margin (`interfaces.rival_gap` < margin), the served `AMBIGUITY_MARGIN` marked.

    .venv/bin/python bench/ambiguity.py --model models/helsinki --city runs/hel-A [--split dev]
    .venv/bin/python bench/ambiguity.py --model models/helsinki --patterns runs/patterns-dev83
    .venv/bin/python bench/ambiguity.py --model models/helsinki --lang2ltl CSV

"Top parse wrong": a city (landmarks.json, train.tsv of `ltl-annotate --templates A|B`): its plan
ends off the trajectory's goal, or it is a recurrence (no template asks one); an annotator pattern
sample (`ltl-annotate --patterns`): it does not fit all the instruction's trajectories; a
Lang2LTL file (evaluation only: only figures are printed): not LTLf-equivalent to the gold.
Choose a margin on dev data only (set A's dev split, a fresh pattern sample), never on set B or
the Lang2LTL file.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Iterator

from ltl_parser_node.annotate import read_patterns
from ltl_parser_node.data import load_city
from ltl_parser_node.evaluate import city_environment, load_any_parser, select_split
from ltl_parser_node.interfaces import (AMBIGUITY_MARGIN, InstructionService, Meaning,
                                        parse_result, rival_gap)
from ltl_parser_node.patterns import holds
from ltl_planner_node import ltl
from ltl_planner_node.planner import PlanningError, plan
from osm_map_server.environment import load_environment

MARGINS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.75, 1.0, 1.5, 2.0)


def readings(result: dict) -> list[Meaning]:
    return [Meaning(result["postfix"], result["score"])] + \
        [Meaning(a["postfix"], a["score"]) for a in result["alternatives"]]


def city_rows(model: Path, city_dir: Path, split: str) -> Iterator[tuple[float, bool]]:
    """(rival gap, top parse wrong) per row of a synthetic city."""
    landmarks = city_dir / "landmarks.json"
    city, env = load_city(landmarks, city_dir / "train.tsv"), city_environment(landmarks)
    service = InstructionService.load(model, env)
    cells = {lm.source_id: lm.cell for lm in env.landmarks}
    for ex in select_split(city.examples, split):
        result = service.answer(ex.utterance)
        if result["error"] is not None:
            yield math.inf, True
            continue
        try:
            flown = plan(env.graph, result["postfix"], cells[ex.trajectory[0]]).landmarks
        except PlanningError:
            flown = []
        goal = city.names_by_id[ex.trajectory[-1]]
        patrol = ltl.semantics(ltl.parse_postfix(result["postfix"])) == ltl.INFINITE
        yield (rival_gap(readings(result), service.exclusive_propositions),
               not flown or flown[-1] != goal or patrol)


def pattern_rows(model: Path, sample: Path) -> Iterator[tuple[float, bool]]:
    """(rival gap, top parse wrong) per instruction of an annotator pattern sample."""
    maps, examples = read_patterns(sample)
    parser = load_any_parser(model)
    for i, ex in enumerate(examples):
        table = maps[ex.map_name].table()
        candidates = parser.with_landmarks(table).parse(ex.utterance)
        if not candidates:
            yield math.inf, True
            continue
        result = parse_result(str(i), ex.utterance, candidates, {p: v[0] for p, v in table.items()})
        top = ltl.parse_postfix(result["postfix"])
        fits = all(holds(top, t) for t in ex.positive) and \
            not any(holds(top, t) for t in ex.negative)
        yield rival_gap(readings(result)), not fits


def lang2ltl_rows(model: Path, csv_path: Path) -> Iterator[tuple[float, bool]]:
    """(rival gap, top parse wrong) per row of a Lang2LTL file, grounded as `ltl-eval
    --patterns` grounds it on Helsinki."""
    from ltl_parser_node.pattern_eval import evaluate_patterns, read_rows
    service = InstructionService.load(model, load_environment("helsinki"))
    gaps: list[float] = []

    class Recorded:  # the service, remembering each answer's rival gap
        names, exclusive_propositions = service.names, service.exclusive_propositions

        def answer(self, text: str) -> dict:
            result = service.answer(text)
            gaps.append(math.inf if result["error"] is not None
                        else rival_gap(readings(result), service.exclusive_propositions))
            return result
    scored = evaluate_patterns(Recorded(), read_rows(csv_path), keep_rows=True)
    yield from zip(gaps, (not row["equivalent"] for row in scored["rows"]))


def report(rows: list[tuple[float, bool]]) -> str:
    wrong = sum(w for _, w in rows)
    lines = [f"{len(rows)} rows, {wrong} top parses wrong",
             "margin  flag rate  precision  recall    F1"]
    for margin in sorted({*MARGINS, AMBIGUITY_MARGIN}):
        flagged = [w for gap, w in rows if gap < margin]
        hits = sum(flagged)
        precision = hits / len(flagged) if flagged else math.nan
        recall = hits / wrong if wrong else math.nan
        f1 = 2 * hits / (len(flagged) + wrong) if flagged or wrong else math.nan
        served = "  <- AMBIGUITY_MARGIN" if margin == AMBIGUITY_MARGIN else ""
        lines.append(f"{margin:6.2f}  {100 * len(flagged) / len(rows):8.1f} %  "
                     f"{100 * precision:8.1f} %  {100 * recall:5.1f} %  {f1:.3f}{served}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", type=Path, default=Path("models/helsinki"))
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--city", type=Path, help="folder with landmarks.json and train.tsv")
    what.add_argument("--patterns", type=Path, help="folder written by ltl-annotate --patterns")
    what.add_argument("--lang2ltl", type=Path, help="a Lang2LTL CSV (evaluation only)")
    ap.add_argument("--split", choices=("all", "train", "dev"), default="all")
    args = ap.parse_args()
    if args.city:
        rows = city_rows(args.model, args.city, args.split)
    elif args.patterns:
        rows = pattern_rows(args.model, args.patterns)
    else:
        rows = lang2ltl_rows(args.model, args.lang2ltl)
    print(report(list(rows)))


if __name__ == "__main__":
    main()
