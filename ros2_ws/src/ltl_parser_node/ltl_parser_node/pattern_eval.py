"""``ltl-eval --patterns``: lifted pattern phrasings, grounded on a map, scored by meaning.

    ltl-eval --patterns CSV --env ENV [--model DIR] [--json OUT]

The CSV has Lang2LTL's columns ``pattern_type, props, utterance, ltl_formula``: an instruction
whose landmarks are placeholders (``a``, ``b``, ...), with its formula in prefix notation over
the same placeholders. Each row's placeholders become distinct landmarks of the environment
(drawn at random, seeded by the row's number, so a run is repeatable), written into the
instruction by name; the instruction is answered as the parser node answers it; and the top
parse counts as right when it is LTLf-equivalent to the reference formula over the same
landmarks (`semantics.equivalent`: MONA through ltlf2dfa). Figures are per pattern type and
overall; no row's text is printed or written. The reference formulas are only compared with,
never trained on.
"""
from __future__ import annotations

import ast
import csv
import random
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from ltl_planner_node import ltl

from ltl_parser_node.interfaces import InstructionService
from ltl_parser_node.semantics import equivalent

COLUMNS = ("pattern_type", "props", "utterance", "ltl_formula")


@dataclass(frozen=True)
class PatternRow:
    pattern_type: str
    placeholders: tuple[str, ...]
    utterance: str
    formula: str


def read_rows(path: Path) -> list[PatternRow]:
    """The CSV's rows; ValueError naming the file for a missing column or bad props."""
    try:
        with Path(path).open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = set(COLUMNS) - set(reader.fieldnames or ())
            if missing:
                raise ValueError(f"{path} lacks column(s) {sorted(missing)}")
            rows = []
            for number, row in enumerate(reader, start=2):
                try:
                    props = ast.literal_eval(row["props"])
                except (ValueError, SyntaxError) as exc:
                    raise ValueError(f"{path}:{number}: props {row['props']!r} is not a list")\
                        from exc
                rows.append(PatternRow(row["pattern_type"], tuple(dict.fromkeys(map(str, props))),
                                       row["utterance"], row["ltl_formula"]))
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror or exc}") from exc
    return rows


def ground_row(row: PatternRow, names: dict[str, str], number: int) -> tuple[str, ltl.Formula]:
    """The instruction with landmark names for its placeholders, and the reference formula
    over their propositions. ``names``: {proposition: name} of the map."""
    rng = random.Random(number)
    chosen = rng.sample(sorted(names), len(row.placeholders))
    text = row.utterance
    for placeholder, prop in zip(row.placeholders, chosen):
        text = re.sub(rf"\b{re.escape(placeholder)}\b", names[prop], text)
    return text, ltl.parse_prefix(row.formula, dict(zip(row.placeholders, chosen)))


def evaluate_patterns(service: InstructionService, rows: Sequence[PatternRow]) -> dict:
    """Per pattern type and overall: rows, LTLf-equivalent top parses, errors."""
    started = time.perf_counter()
    names = service.names
    if len(names) < max((len(r.placeholders) for r in rows), default=0):
        raise ValueError(f"the map has {len(names)} landmarks, fewer than a row needs")
    by_type: dict[str, dict[str, int]] = {}
    for number, row in enumerate(rows):
        text, gold = ground_row(row, names, number)
        result = service.answer(text)
        counts = by_type.setdefault(row.pattern_type, {"n": 0, "equivalent": 0, "errors": 0})
        counts["n"] += 1
        if result["error"] is not None:
            counts["errors"] += 1
        elif equivalent(result["postfix"], gold):
            counts["equivalent"] += 1
    types = {t: {**c, "accuracy": c["equivalent"] / c["n"]} for t, c in sorted(by_type.items())}
    n = sum(c["n"] for c in types.values())
    right = sum(c["equivalent"] for c in types.values())
    return {"n": n, "equivalent": right, "accuracy": right / n if n else 0.0,
            "lowest_type": min(types, key=lambda t: types[t]["accuracy"]) if types else None,
            "types": types, "seconds": round(time.perf_counter() - started, 1)}


def format_patterns(result: dict, label: str) -> str:
    lines = [f"{'pattern type':<30}{'rows':>6}{'equiv %':>9}{'errors':>8}   ({label})"]
    for name, t in result["types"].items():
        lines.append(f"{name:<30}{t['n']:>6}{100 * t['accuracy']:>9.1f}{t['errors']:>8}")
    lines.append(f"{'all':<30}{result['n']:>6}{100 * result['accuracy']:>9.1f}"
                 f"{sum(t['errors'] for t in result['types'].values()):>8}")
    return "\n".join(lines)
