"""Scores of a predicted landmark sequence against the true trajectory (the paper's Table IV).

Per row, with ``predicted`` the plan's landmark names (``None`` when parsing or planning failed)
and ``truth`` the trajectory's landmark names, both in visiting order:

- goal-state accuracy: 1 when the last predicted landmark equals the last true one;
- edit distance: Levenshtein distance (insert, delete, substitute, each cost 1) between the
  two landmark sequences;
- landmark precision / recall: over the multisets of landmarks, |pred ∩ true| / |pred| and
  |pred ∩ true| / |true| (the same as over sets when no landmark repeats);
- a failure scores as the empty sequence: goal wrong, precision and recall 0, edit distance
  len(truth). Failures are counted, never skipped.

A corpus score averages the rows (macro average), so every instruction weighs the same.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Iterable, Sequence


@dataclass(frozen=True)
class RowScore:
    """The scores of one instruction."""

    goal_correct: bool
    edit_distance: int
    precision: float
    recall: float
    failed: bool


def edit_distance(a: Sequence[str], b: Sequence[str]) -> int:
    """Levenshtein distance between two sequences (unit costs)."""
    previous = list(range(len(b) + 1))
    for i, x in enumerate(a, start=1):
        current = [i]
        for j, y in enumerate(b, start=1):
            current.append(min(previous[j] + 1, current[j - 1] + 1, previous[j - 1] + (x != y)))
        previous = current
    return previous[-1]


def landmark_precision_recall(predicted: Sequence[str],
                              truth: Sequence[str]) -> tuple[float, float]:
    """Multiset precision and recall of the predicted landmarks; 0 for an empty side."""
    common = sum((Counter(predicted) & Counter(truth)).values())
    precision = common / len(predicted) if predicted else 0.0
    recall = common / len(truth) if truth else 0.0
    return precision, recall


def score_row(predicted: Sequence[str] | None, truth: Sequence[str]) -> RowScore:
    """Score one prediction; ``None`` (a parse or plan failure) scores as the empty sequence."""
    if not truth:
        raise ValueError("the true trajectory must have at least one landmark")
    sequence = list(predicted or ())
    precision, recall = landmark_precision_recall(sequence, truth)
    return RowScore(goal_correct=bool(sequence) and sequence[-1] == truth[-1],
                    edit_distance=edit_distance(sequence, truth),
                    precision=precision, recall=recall, failed=predicted is None)


def summarize(scores: Iterable[RowScore]) -> dict:
    """Macro averages -> {"n", "goal_accuracy" (fraction), "edit_distance", "precision",
    "recall", "failures"}; averages are 0.0 for an empty corpus."""
    rows = list(scores)
    n = len(rows)

    def mean(values: Iterable[float]) -> float:
        return sum(values) / n if n else 0.0

    return {"n": n,
            "goal_accuracy": mean(r.goal_correct for r in rows),
            "edit_distance": mean(r.edit_distance for r in rows),
            "precision": mean(r.precision for r in rows),
            "recall": mean(r.recall for r in rows),
            "failures": sum(r.failed for r in rows)}
