"""``ltl-eval --patterns``: lifted pattern phrasings, grounded on a map, scored by meaning.

    ltl-eval --patterns CSV --env ENV [--model DIR] [--json OUT [--rows]]

The CSV has Lang2LTL's columns ``pattern_type, props, utterance, ltl_formula``: an instruction
whose landmarks are placeholders (``a``, ``b``, ...), with its formula in prefix notation over
the same placeholders. Each row's placeholders become distinct landmarks of the environment
(drawn at random, seeded by the row's number, so a run is repeatable), written into the
instruction by name; the instruction is answered as the parser node answers it; and the top
parse counts as right when it is LTLf-equivalent to the reference formula over the same
landmarks (`semantics.equivalent`: MONA through ltlf2dfa). Figures are per pattern type and
overall; no row's text is printed or written. The reference formulas are only compared with,
never trained on. With ``--rows`` the JSON also holds, per row, its pattern type, the reference
formula and the top parse, both *lifted* (the landmarks back to the row's placeholders, a
landmark the row did not name as ``?``): the error analysis reads what was parsed instead, by
meaning, never by the instruction's words (`tabulate_shapes`).

Two measures. Strict LTLf equivalence, over every finite trace, is the headline, which the
issue's targets are judged on. On-map equivalence (`semantics.equivalent(..., exclusive=True)`)
is over the traces the map can give: on a map whose states hold at most one proposition
(`Environment.exclusive_propositions`) no trace has a step where two of the row's landmarks
hold, as no flight has, so an on-map equivalent parse flies as the reference would; recurrences
are compared strictly (`semantics`), and on any other map it is the strict measure.

The result (the JSON of ``--json``): ``n``, ``equivalent`` (strictly equivalent top parses),
``accuracy`` (their share), ``on_map`` and ``on_map_accuracy`` (the same, on-map),
``exclusive_propositions`` (whether the map's states are exclusive, so whether the measures can
differ), ``lowest_type`` and ``lowest_type_on_map``, ``types`` ({type: {"n", "equivalent",
"accuracy", "on_map", "on_map_accuracy", "errors"}}, ``errors`` counting error results),
``seconds``, and with ``--rows`` ``rows`` ({"type", "gold", "parse", "equivalent", "on_map"});
``ltl-eval`` adds ``csv``, ``environment`` and ``model``.
"""
from __future__ import annotations

import ast
import csv
import random
import re
import time
from collections import Counter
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


@dataclass(frozen=True)
class GroundedRow:
    text: str
    gold: ltl.Formula
    placeholder_of: dict[str, str]
    """{proposition: placeholder} of the landmarks drawn for the row."""


def ground_row(row: PatternRow, names: dict[str, str], number: int) -> GroundedRow:
    """The instruction with landmark names for its placeholders, and the reference formula
    over their propositions. ``names``: {proposition: name} of the map."""
    rng = random.Random(number)
    chosen = rng.sample(sorted(names), len(row.placeholders))
    text = row.utterance
    for placeholder, prop in zip(row.placeholders, chosen):
        text = re.sub(rf"\b{re.escape(placeholder)}\b", names[prop], text)
    return GroundedRow(text, ltl.parse_prefix(row.formula, dict(zip(row.placeholders, chosen))),
                       dict(zip(chosen, row.placeholders)))


UNNAMED = "?"
"""A lifted parse's landmark that the row did not name."""


def lift(postfix: str, placeholder_of: dict[str, str]) -> str:
    """A grounded postfix formula in infix over the row's placeholders."""
    lifted = {prop: ltl.proposition(p) for prop, p in placeholder_of.items()}
    tokens = [lifted.get(t, "at_unnamed") if ltl.is_proposition(t) else t
              for t in ltl.tokenize(postfix)]
    infix = ltl.to_infix(ltl.parse_postfix(tokens))
    return re.sub(r"\bat_(\w+)", lambda m: UNNAMED if m[1] == "unnamed" else m[1], infix)


def evaluate_patterns(service: InstructionService, rows: Sequence[PatternRow],
                      keep_rows: bool = False) -> dict:
    """Per pattern type and overall: rows, strictly and on-map LTLf-equivalent top parses,
    errors; with keep_rows also each row lifted (type, gold, parse, equivalent, on_map), no
    text. The module docstring lists the keys."""
    started = time.perf_counter()
    names = service.names
    if len(names) < max((len(r.placeholders) for r in rows), default=0):
        raise ValueError(f"the map has {len(names)} landmarks, fewer than a row needs")
    by_type: dict[str, dict[str, int]] = {}
    lifted: list[dict] = []
    for number, row in enumerate(rows):
        grounded = ground_row(row, names, number)
        result = service.answer(grounded.text)
        counts = by_type.setdefault(row.pattern_type,
                                    {"n": 0, "equivalent": 0, "on_map": 0, "errors": 0})
        counts["n"] += 1
        right = result["error"] is None and equivalent(result["postfix"], grounded.gold)
        on_map = right or (result["error"] is None and service.exclusive_propositions
                           and equivalent(result["postfix"], grounded.gold, exclusive=True))
        counts["errors"] += result["error"] is not None
        counts["equivalent"] += right
        counts["on_map"] += on_map
        if keep_rows:
            lifted.append({
                "type": row.pattern_type,
                "gold": lift(ltl.to_postfix(grounded.gold), grounded.placeholder_of),
                "parse": None if result["error"] is not None
                else lift(result["postfix"], grounded.placeholder_of),
                "equivalent": right, "on_map": on_map})
    types = {t: {**c, "accuracy": c["equivalent"] / c["n"],
                 "on_map_accuracy": c["on_map"] / c["n"]} for t, c in sorted(by_type.items())}
    n = sum(c["n"] for c in types.values())
    right = sum(c["equivalent"] for c in types.values())
    on_map = sum(c["on_map"] for c in types.values())
    lowest = {key: min(types, key=lambda t: types[t][key]) if types else None
              for key in ("accuracy", "on_map_accuracy")}
    return {"n": n, "equivalent": right, "accuracy": right / n if n else 0.0,
            "on_map": on_map, "on_map_accuracy": on_map / n if n else 0.0,
            "exclusive_propositions": service.exclusive_propositions,
            "lowest_type": lowest["accuracy"], "lowest_type_on_map": lowest["on_map_accuracy"],
            "types": types, "seconds": round(time.perf_counter() - started, 1),
            **({"rows": lifted} if keep_rows else {})}


def format_patterns(result: dict, label: str) -> str:
    """The table: per type and overall, strict and on-map equivalent %, errors."""
    lines = [f"{'pattern type':<30}{'rows':>6}{'equiv %':>9}{'on-map %':>10}{'errors':>8}"
             f"   ({label})"]
    for name, t in result["types"].items():
        lines.append(f"{name:<30}{t['n']:>6}{100 * t['accuracy']:>9.1f}"
                     f"{100 * t['on_map_accuracy']:>10.1f}{t['errors']:>8}")
    lines.append(f"{'all':<30}{result['n']:>6}{100 * result['accuracy']:>9.1f}"
                 f"{100 * result['on_map_accuracy']:>10.1f}"
                 f"{sum(t['errors'] for t in result['types'].values()):>8}")
    if not result["exclusive_propositions"]:
        lines.append("(this map's states may hold several propositions: on-map is strict)")
    return "\n".join(lines)


def tabulate_shapes(lifted_rows: Sequence[dict], types: Sequence[str] | None = None,
                    top: int = 6) -> str:
    """Per pattern type (those given, else all): its most common (gold, parse) pairs among the
    rows read wrong, with counts: what the parser reads instead, by meaning."""
    by_type: dict[str, list[dict]] = {}
    for row in lifted_rows:
        by_type.setdefault(row["type"], []).append(row)
    lines = []
    for name in types or sorted(by_type):
        group = by_type.get(name, [])
        wrong = Counter((r["gold"], r["parse"] or "(error)") for r in group if not r["equivalent"])
        lines.append(f"{name}: {len(group)} rows, {len(group) - sum(wrong.values())} right")
        for (gold, parse), count in wrong.most_common(top):
            lines.append(f"  {count:>3}  gold  {gold}\n       parse {parse}")
    return "\n".join(lines)
