"""How many instructions of a synthetic city does a model read as a recurrence (`ltl.semantics`
INFINITE: the planner flies it as a patrol, forever)? No template of `ltl-annotate --templates`
asks one, so each is a misreading.

    .venv/bin/python bench/recurrences.py --model models/helsinki --city runs/hel-A [--split all]
"""
from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from ltl_parser_node.data import load_city
from ltl_parser_node.evaluate import city_environment, select_split
from ltl_parser_node.interfaces import InstructionService
from ltl_planner_node import ltl


def recurrences(model: Path, city_dir: Path, split: str) -> tuple[int, int, Counter]:
    """(recurrences, rows, the recurrent top readings' postfix shapes with their counts)."""
    landmarks = city_dir / "landmarks.json"
    city, env = load_city(landmarks, city_dir / "train.tsv"), city_environment(landmarks)
    service = InstructionService.load(model, env)
    rows = select_split(city.examples, split)
    shapes: Counter = Counter()
    for ex in rows:
        result = service.answer(ex.utterance)
        if result["error"] is None and \
                ltl.semantics(ltl.parse_postfix(result["postfix"])) == ltl.INFINITE:
            tokens = result["postfix"].split()
            shapes[" ".join(t if t in ltl.OPERATORS else "x" for t in tokens)] += 1
    return sum(shapes.values()), len(rows), shapes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--city", type=Path, required=True,
                    help="folder with landmarks.json, train.tsv")
    ap.add_argument("--split", default="all", choices=("all", "train", "dev"))
    args = ap.parse_args()
    found, total, shapes = recurrences(args.model, args.city, args.split)
    print(f"{args.model}: {found} of {total} instructions ({args.split}) read as a recurrence")
    for shape, n in shapes.most_common(5):
        print(f"  {n:4d}  {shape}")


if __name__ == "__main__":
    main()
