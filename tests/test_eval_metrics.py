"""The evaluation metrics on hand-made cases."""
import pytest

from ltl_parser_node.metrics import (edit_distance, landmark_precision_recall, score_row,
                                     summarize)


@pytest.mark.parametrize("a, b, distance", [
    ([], [], 0),
    (["A"], [], 1),
    ([], ["A", "B"], 2),
    (["A", "B", "C"], ["A", "B", "C"], 0),
    (["A", "B", "C"], ["A", "C"], 1),            # one deletion
    (["A", "C"], ["A", "X", "C"], 1),            # one insertion
    (["A", "B", "C"], ["A", "X", "C"], 1),       # one substitution
    (["A", "B"], ["B", "A"], 2),                 # a swap is two edits
    (list("kitten"), list("sitting"), 3),
])
def test_edit_distance(a, b, distance):
    assert edit_distance(a, b) == distance == edit_distance(b, a)


def test_precision_recall_over_multisets():
    assert landmark_precision_recall(["A", "B", "C", "D"], ["A", "C"]) == (0.5, 1.0)
    assert landmark_precision_recall(["A", "C"], ["A", "B", "C", "D"]) == (1.0, 0.5)
    assert landmark_precision_recall(["A", "A", "B"], ["A", "B"]) == (pytest.approx(2 / 3), 1.0)
    assert landmark_precision_recall([], ["A"]) == (0.0, 0.0)


def test_goal_is_the_last_landmark_only():
    right_goal = score_row(["A", "X", "C"], ["A", "B", "C"])
    assert right_goal.goal_correct and right_goal.edit_distance == 1 and not right_goal.failed
    wrong_goal = score_row(["A", "B", "C", "D"], ["A", "B", "C"])
    assert not wrong_goal.goal_correct and wrong_goal.recall == 1.0
    assert wrong_goal.precision == 0.75


def test_failure_scores_as_empty_and_is_counted():
    failure = score_row(None, ["A", "B", "C"])
    assert failure.failed and not failure.goal_correct
    assert (failure.edit_distance, failure.precision, failure.recall) == (3, 0.0, 0.0)
    with pytest.raises(ValueError):
        score_row(["A"], [])


def test_summary_averages_rows_and_counts_failures():
    scores = [score_row(["A", "B"], ["A", "B"]), score_row(["A", "C"], ["A", "B"]),
              score_row(None, ["A", "B", "C", "D"]), score_row(["B"], ["A", "B"])]
    summary = summarize(scores)
    assert summary == {"n": 4, "goal_accuracy": 0.5, "edit_distance": pytest.approx(6 / 4),
                       "precision": pytest.approx((1 + 0.5 + 0 + 1) / 4),
                       "recall": pytest.approx((1 + 0.5 + 0 + 0.5) / 4), "failures": 1}
    assert summarize([])["n"] == 0 and summarize([])["goal_accuracy"] == 0.0
