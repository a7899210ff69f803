"""Progression throughput: (formula, trajectory) reward checks per second, as the parser's
training computes them: beam-sized batches of candidate formulas over 2-10-state trajectories.

Run by hand: .venv/bin/python bench/bench_ltl.py
"""
from __future__ import annotations

import random
import time

from ltl_planner_node import ltl

LANDMARKS = [f"at_l{i}" for i in range(15)]
BEAM = 20


def candidate(rng: random.Random) -> ltl.Formula:
    """A formula of the shapes beam search proposes: ordered visits, maybe avoid, maybe until."""
    visits = rng.sample(LANDMARKS, rng.randint(1, 4))
    f: ltl.Formula = visits[-1]
    for lm in reversed(visits[:-1]):
        f = ("&", lm, ("F", f)) if rng.random() < 0.8 else ("U", ("!", f), lm)
    f = ("F", f)
    if rng.random() < 0.3:
        f = ("&", f, ("G", ("!", rng.choice(LANDMARKS))))
    return f


def trajectory(rng: random.Random) -> list[set[str]]:
    return [{lm} for lm in rng.sample(LANDMARKS, rng.randint(2, 10))]


def run(n_instructions: int, epochs: int, seed: int = 0) -> None:
    rng = random.Random(seed)
    batches = [([candidate(rng) for _ in range(BEAM)], trajectory(rng))
               for _ in range(n_instructions)]
    for epoch in range(epochs):
        start = time.perf_counter()
        accepted = sum(ltl.accepts(f, trace) for fs, trace in batches for f in fs)
        seconds = time.perf_counter() - start
        checks = n_instructions * BEAM
        print(f"epoch {epoch}: {checks:,} checks in {seconds:.3f} s = {checks / seconds:,.0f}/s "
              f"({accepted:,} accepted; caches {'cold' if epoch == 0 else 'warm'})")


if __name__ == "__main__":
    print(f"beam {BEAM}, {len(LANDMARKS)} landmarks, trajectories of 2-10 states")
    run(n_instructions=5000, epochs=3)
