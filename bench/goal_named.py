"""How often the paper's instructions name their goal, and what guessing unnamed goals gains.

A parser that grounds the landmarks an instruction names gets the goal right only when the goal
is named (or by luck). This prints, per city of the paper's data, the share of dev rows (and of
all rows) whose goal is named, and the dev goal accuracy of two untrained readers: "the landmark
named last is the goal", and the same with a guess learned on the train rows ("rows whose last
named landmark is L end most often at G"). No model is involved.

    .venv/bin/python bench/goal_named.py [--data ../shared/data/rss2020-osm]
"""
from __future__ import annotations

import argparse
from collections import Counter, defaultdict
from pathlib import Path
from typing import Sequence

from ltl_parser_node.data import load_city_dir, split_by_trajectory
from ltl_parser_node.evaluate import city_dirs, city_environment, goal_named, landmark_matcher
from ltl_parser_node.text import LandmarkMatcher, words

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "rss2020-osm"


def last_named(matcher: LandmarkMatcher, utterance: str) -> str | None:
    mentions = matcher.find(words(utterance))
    return mentions[-1].proposition if mentions else None


def city_figures(directory: Path) -> dict[str, float]:
    city = load_city_dir(directory)
    env = city_environment(city.landmarks_path)
    matcher = landmark_matcher(env)
    goal = {lm.source_id: lm.proposition for lm in env.landmarks}
    train, dev = split_by_trajectory(city.examples)
    ends_after: dict[str | None, Counter] = defaultdict(Counter)
    for ex in train:
        ends_after[last_named(matcher, ex.utterance)][goal[ex.trajectory[-1]]] += 1
    last_right = guess_right = 0
    for ex in dev:
        last, truth = last_named(matcher, ex.utterance), goal[ex.trajectory[-1]]
        seen = ends_after.get(last)
        guess = seen.most_common(1)[0][0] if seen else last
        last_right += last == truth
        guess_right += guess == truth
    n = len(dev)
    return {"named_dev": sum(goal_named(env, dev)) / n,
            "named_all": sum(goal_named(env, city.examples)) / len(city.examples),
            "last_named": last_right / n, "learned_guess": guess_right / n}


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="the paper's data folder")
    args = ap.parse_args(argv)
    columns = ("named_dev", "named_all", "last_named", "learned_guess")
    print(f"{'city':<14}" + "".join(f"{c:>15}" for c in columns))
    figures = {d.name: city_figures(d) for d in city_dirs(args.data)}
    for name, row in figures.items():
        print(f"{name:<14}" + "".join(f"{100 * row[c]:>15.1f}" for c in columns))
    print(f"{'average':<14}" + "".join(
        f"{100 * sum(r[c] for r in figures.values()) / len(figures):>15.1f}" for c in columns))


if __name__ == "__main__":
    main()
