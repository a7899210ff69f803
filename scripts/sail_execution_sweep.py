"""Choose how SAIL sentences and paragraphs are executed (`sail.Execution`) on the folds' DEV
paragraphs only: each fold's model (MODELS_DIR/sail-<map>, one parser or an ensemble,
`model.Ensemble.load`) on the 10% of its two training maps' paragraphs that training held out for
model selection; the test maps are never read.

    .venv/bin/python scripts/sail_execution_sweep.py ../shared/data/sail models [--json OUT]

Prints, for every setting of the grid, the pooled dev goal accuracy of paragraphs (read whole)
and of single sentences, best paragraph figure first. One setting is then used for all three
folds (`sail.PARAGRAPH_EXECUTION`, `sail.SINGLE_EXECUTION`)."""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from dataclasses import asdict
from pathlib import Path

from ltl_parser_node import sail
from ltl_parser_node.model import Ensemble
from ltl_parser_node.sail_data import MAP_NAMES

FORMULAS = (1, 3, 5, 20)
ENDS = (1, 4, 8)
BEAMS = (1, 4, 16)
COST_WEIGHTS = (0.0, 0.25, 0.5, 1.0)
START_HEADINGS = (False, True)  # given, or read from the sentences


def simplicity(setting: sail.Execution) -> tuple:
    """Ties go to the given start heading, the smaller search and the lighter cost weight."""
    return (setting.read_start_heading, setting.beam, setting.formulas, setting.ends,
            setting.cost_weight)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("models", type=Path)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    folds = []
    for name in MAP_NAMES:
        parser = Ensemble.load(sail.fold_model_dir(args.models, name))
        for env, paragraphs, _ in sail.fold_paragraphs(args.data, name, "dev"):
            folds.append((sail.Follower(parser, sail.Walker(env)), paragraphs))
    n_paragraphs = sum(len(p) for _, p in folds)
    n_sentences = sum(len(q.sentences) for _, p in folds for q in p)
    singles: dict[tuple, float] = {}
    results = []
    grid = [sail.SENTENCE_BY_SENTENCE] + [
        sail.Execution(k, e, b, w, h) for k, e, b, w, h in itertools.product(
            FORMULAS, ENDS, BEAMS, COST_WEIGHTS, START_HEADINGS)]
    for i, setting in enumerate(grid):
        multi = sum(sail.score_paragraph(f, p, setting) for f, ps in folds for p in ps)
        key = (setting.formulas, setting.ends, setting.cost_weight)
        if key not in singles:
            singles[key] = sum(sail.score_sentence(f, s, setting).goal_correct
                               for f, ps in folds for p in ps for s in p.sentences)
        results.append({**asdict(setting), "multi": multi / n_paragraphs,
                        "single": singles[key] / n_sentences})
        if i % 20 == 0:
            print(f"{i + 1}/{len(grid)} settings", file=sys.stderr, flush=True)
    print(f"dev: {n_paragraphs} paragraphs, {n_sentences} sentences (3 folds pooled)")
    print(f"{'formulas':>9}{'ends':>6}{'beam':>6}{'weight':>8}{'heading':>9}{'multi %':>9}"
          f"{'single %':>10}")
    ranked = sorted(results, key=lambda r: (-r["multi"], simplicity(sail.Execution(
        r["formulas"], r["ends"], r["beam"], r["cost_weight"], r["read_start_heading"]))))
    for r in ranked:
        heading = "read" if r["read_start_heading"] else "given"
        print(f"{r['formulas']:>9}{r['ends']:>6}{r['beam']:>6}{r['cost_weight']:>8g}"
              f"{heading:>9}{100 * r['multi']:>9.2f}{100 * r['single']:>10.2f}")
    if args.json:
        args.json.write_text(json.dumps({"paragraphs": n_paragraphs, "sentences": n_sentences,
                                         "results": ranked}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
