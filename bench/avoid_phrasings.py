"""Does the Helsinki parser keep "never over X" clauses phrased in words it never trained on?

Three sets of instructions, each asking to reach a goal while keeping away from another landmark:
- the human paraphrases of "always avoid a" in lang2ltl-symbolic (pattern global_avoidance, one
  landmark), with a Helsinki landmark for ``a`` and a goal added before or after;
- the synthetic annotator's held-out template set B, trajectories with an avoid clause;
- `OWN_CASES`, written for this bench: one task (visit, sequence, landing, patrol) with an
  avoid clause attached by "but", "while", "without", ", and" or a sentence of its own;
- `ATTACHED_FORMS` over `ATTACHED_PAIRS`: "go to X" with "but avoid Y", "but never fly over Y",
  "while avoiding Y", "without flying over Y", each connective scored on its own.
For each, the share of top parses holding ``G !x`` for the landmark to avoid, and holding the
goal. The lang2ltl formulas are never read: only which landmark the text asks to avoid.

    .venv/bin/python bench/avoid_phrasings.py [--model models/helsinki] [--raw]

``--raw`` reads the words as they are, without `text.canonical_avoid`, for comparison.
"""
from __future__ import annotations

import argparse
import csv
import random
import re
from pathlib import Path
from typing import Sequence

from ltl_parser_node import text
from ltl_parser_node.annotate import annotate
from ltl_parser_node.interfaces import environment_landmarks
from ltl_parser_node.model import SemanticParser
from ltl_planner_node import ltl
from osm_map_server.environment import load_environment

ROOT = Path(__file__).resolve().parents[1]
LANG2LTL = ROOT.parent / "shared" / "data" / "lang2ltl-symbolic" / "symbolic_batch12_noperm.csv"
FORMS = ("Go to the {goal}, {avoid}.", "{avoid}. Fly to the {goal}.")
OWN_CASES = (
    ("Go to the Ateneum but never fly over the railway station", "Ateneum",
     "Helsinki Central Railway Station"),
    ("go to Porthania but avoid Kinopalatsi", "Porthania", "Kinopalatsi"),
    ("Fly to Kaisa-talo while avoiding the Ateneum", "Kaisa-talo", "Ateneum"),
    ("head to the National Theatre without flying over Kinopalatsi",
     "Finnish National Theatre", "Kinopalatsi"),
    ("Go to Porthania and then the Ateneum, but never over Metsätalo", "Ateneum", "Metsätalo"),
    ("visit Kinopalatsi and Porthania but stay away from Kaisa-talo", "Porthania", "Kaisa-talo"),
    ("Land at the Ateneum, but don't go anywhere near the National Theatre", "Ateneum",
     "Finnish National Theatre"),
    ("Keep flying between Porthania and Kinopalatsi, but never over the Ateneum", "Kinopalatsi",
     "Ateneum"),
    ("Go to Metsätalo. Do not fly over Porthania on the way.", "Metsätalo", "Porthania"),
    ("Make your way to the Ateneum and make sure you don't pass over Kaisa-talo", "Ateneum",
     "Kaisa-talo"),
    ("Without going over the railway station, fly to Porthania", "Porthania",
     "Helsinki Central Railway Station"),
    ("I want you at Kinopalatsi, but the Ateneum is off limits", "Kinopalatsi", "Ateneum"),
)

ATTACHED_FORMS = ("go to {x} but avoid {y}", "Go to {x} but never fly over {y}",
                  "fly to {x} while avoiding {y}", "go to {x} without flying over {y}")
ATTACHED_PAIRS = (("the Ateneum", "Kinopalatsi"), ("Porthania", "the Ateneum"),
                  ("Kaisa-talo", "Porthania"), ("Metsätalo", "the railway station"),
                  ("the National Theatre", "Kaisa-talo"), ("Porthania", "Kinopalatsi"))
SAID = {"the Ateneum": "Ateneum", "the railway station": "Helsinki Central Railway Station",
        "the National Theatre": "Finnish National Theatre"}


def lang2ltl_cases(names: Sequence[str], path: Path) -> list[tuple[str, str, str]]:
    """(instruction, goal, landmark to avoid) from each one-landmark global_avoidance row."""
    rng = random.Random(0)
    cases = []
    with path.open(newline="", encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f)
                if r["pattern_type"] == "global_avoidance" and r["props"] == "['a']"]
    for row in rows:
        for form in FORMS:
            goal, avoid = rng.sample(list(names), 2)
            phrase = re.sub(r"\ba\b", avoid, row["utterance"])
            cases.append((form.format(goal=goal, avoid=phrase), goal, avoid))
    return cases


def template_b_cases(env) -> list[tuple[str, str, str]]:
    return [(u, a.intent.waypoints[-1], a.intent.avoid) for a in annotate(env, 100, 1, "B")
            if a.intent.avoid is not None for u in a.utterances]


def score(parser: SemanticParser, cases: list[tuple[str, str, str]]) -> str:
    kept = reached = 0
    for instruction, goal, avoid in cases:
        best = parser.parse(instruction)[0].postfix
        kept += f"{ltl.proposition(avoid)} ! G" in best
        reached += ltl.proposition(goal) in best.split()
    n = len(cases)
    return f"avoid kept {kept}/{n} ({100 * kept / n:.0f}%), goal in formula {reached}/{n}"


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=ROOT / "models" / "helsinki")
    ap.add_argument("--lang2ltl", type=Path, default=LANG2LTL)
    ap.add_argument("--raw", action="store_true", help="without text.canonical_avoid")
    args = ap.parse_args(argv)
    if args.raw:
        text.canonical_avoid = list
    env = load_environment("helsinki")
    parser = SemanticParser.load(args.model).with_landmarks(environment_landmarks(env))
    human = lang2ltl_cases(list(env.names.values()), args.lang2ltl)
    print(f"lang2ltl global avoidance: {score(parser, human)}")
    print(f"template set B:            {score(parser, template_b_cases(env))}")
    print(f"own phrasings:             {score(parser, list(OWN_CASES))}")
    for form in ATTACHED_FORMS:
        cases = [(form.format(x=x, y=y), SAID.get(x, x), SAID.get(y, y))
                 for x, y in ATTACHED_PAIRS]
        print(f"{form!r:38} {score(parser, cases)}")


if __name__ == "__main__":
    main()
