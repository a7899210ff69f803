"""Choose how SAIL sentences and paragraphs are executed (`sail.Execution`) on the folds' DEV
paragraphs only: each fold's model (MODELS_DIR/sail-<map>, one parser or an ensemble,
`model.Ensemble.load`) on the 10% of its two training maps' paragraphs that training held out for
model selection; the test maps are never read.

    .venv/bin/python scripts/sail_execution_sweep.py ../shared/data/sail models [--json OUT]
    .venv/bin/python scripts/sail_execution_sweep.py ../shared/data/sail models --consensus

Prints, for every setting of the grid, the pooled dev goal accuracy of paragraphs (read whole)
and of single sentences, best paragraph figure first. One setting is then used for all three
folds (`sail.PARAGRAPH_EXECUTION`, `sail.SINGLE_EXECUTION`). With --consensus the grid is
minimum-Bayes-risk execution instead (`sail.Execution.consensus`: formulas x what readings agree
on x temperature, and each formula count without it) applied to the kept single-sentence and
paragraph settings, best single-sentence figure first."""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from dataclasses import asdict, replace
from pathlib import Path

from ltl_parser_node import sail
from ltl_parser_node.model import Ensemble
from ltl_parser_node.sail_data import MAP_NAMES

FORMULAS = (1, 3, 5, 20)
ENDS = (1, 4, 8)
BEAMS = (1, 4, 16)
COST_WEIGHTS = (0.0, 0.25, 0.5, 1.0)
START_HEADINGS = (False, True)  # given, or read from the sentences
CONSENSUS_FORMULAS = (5, 10, 20)
TEMPERATURES = (0.5, 1.0, 2.0)


def simplicity(setting: sail.Execution) -> tuple:
    """Ties go to the given start heading, the smaller search and the lighter cost weight, then
    to no consensus, fewer formulas, the model's own temperature and the end intersection (what
    goal accuracy judges)."""
    return (setting.read_start_heading, setting.beam, setting.formulas, setting.ends,
            setting.cost_weight, setting.consensus is not None, abs(setting.temperature - 1.0),
            setting.consensus != "intersection")


def execution_grid() -> list[sail.Execution]:
    return [sail.SENTENCE_BY_SENTENCE] + [
        sail.Execution(k, e, b, w, h) for k, e, b, w, h in itertools.product(
            FORMULAS, ENDS, BEAMS, COST_WEIGHTS, START_HEADINGS)]


def consensus_grid() -> list[dict]:
    """Each (formulas, consensus, temperature) over the kept settings: without consensus
    (temperature unused), then by end intersection and by end pose at each temperature."""
    choices = [(k, None, 1.0) for k in CONSENSUS_FORMULAS] + list(
        itertools.product(CONSENSUS_FORMULAS, sail.CONSENSUS, TEMPERATURES))
    return [{"formulas": k, "consensus": c, "temperature": t} for k, c, t in choices]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("models", type=Path)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--consensus", action="store_true",
                    help="sweep minimum-Bayes-risk execution over the kept settings")
    args = ap.parse_args(argv)
    folds = []
    for name in MAP_NAMES:
        parser = Ensemble.load(sail.fold_model_dir(args.models, name))
        for env, paragraphs, _ in sail.fold_paragraphs(args.data, name, "dev"):
            folds.append((sail.Follower(parser, sail.Walker(env)), paragraphs))
    n_paragraphs = sum(len(p) for _, p in folds)
    n_sentences = sum(len(q.sentences) for _, p in folds for q in p)
    singles: dict[tuple, float] = {}

    def single(setting: sail.Execution) -> float:
        """Dev single-sentence goal accuracy (paragraph-only fields do not change it)."""
        key = (setting.formulas, setting.ends, setting.cost_weight, setting.consensus,
               setting.temperature)
        if key not in singles:
            singles[key] = sum(sail.score_sentence(f, s, setting).goal_correct
                               for f, ps in folds for p in ps for s in p.sentences) / n_sentences
        return singles[key]

    def multi(setting: sail.Execution) -> float:
        return sum(sail.score_paragraph(f, p, setting) for f, ps in folds for p in ps) / \
            n_paragraphs

    if args.consensus:
        grid = [(replace(sail.SINGLE_EXECUTION, **c), replace(sail.PARAGRAPH_EXECUTION, **c))
                for c in consensus_grid()]
    else:
        grid = [(setting, setting) for setting in execution_grid()]
    results = []
    for i, (one, whole) in enumerate(grid):
        results.append({**asdict(whole), "multi": multi(whole), "single": single(one)})
        if i % 20 == 0:
            print(f"{i + 1}/{len(grid)} settings", file=sys.stderr, flush=True)
    print(f"dev: {n_paragraphs} paragraphs, {n_sentences} sentences (3 folds pooled)")
    figure = "single" if args.consensus else "multi"
    ranked = sorted(results, key=lambda r: (-r[figure], simplicity(sail.Execution(**{
        k: v for k, v in r.items() if k not in ("multi", "single")}))))
    print(f"{'formulas':>9}{'ends':>6}{'beam':>6}{'weight':>8}{'heading':>9}{'consensus':>14}"
          f"{'T':>5}{'multi %':>9}{'single %':>10}")
    for r in ranked:
        heading = "read" if r["read_start_heading"] else "given"
        print(f"{r['formulas']:>9}{r['ends']:>6}{r['beam']:>6}{r['cost_weight']:>8g}"
              f"{heading:>9}{r['consensus'] or '-':>14}{r['temperature']:>5g}"
              f"{100 * r['multi']:>9.2f}{100 * r['single']:>10.2f}")
    if args.consensus:
        print("(single sentences: the kept single setting with the row's formulas, consensus and "
              "temperature; paragraphs: the kept paragraph setting with them)")
    if args.json:
        args.json.write_text(json.dumps({"paragraphs": n_paragraphs, "sentences": n_sentences,
                                         "results": ranked}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
