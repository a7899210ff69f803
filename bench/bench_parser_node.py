"""Parser node latency: what one /instruction costs the node before it publishes (instruction
checks, landmark-mention guard, beam search, result JSON), on one CPU thread.

    .venv/bin/python bench/bench_parser_node.py [--model models/helsinki] [--env helsinki]
        [--tsv runs/helsinki-synth-B/train.tsv] [--beam 20] [--repeat 3]

Without --tsv it annotates 50 fresh Helsinki trajectories with the held-out template set B.
Prints p50 / p90 / max milliseconds per instruction.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

from ltl_parser_node.annotate import annotate
from ltl_parser_node.data import load_city
from ltl_parser_node.interfaces import InstructionService, result_to_json
from osm_map_server.environment import load_environment

ROOT = Path(__file__).resolve().parent.parent


def instructions(env, tsv: Path | None) -> list[str]:
    if tsv is not None:
        return [ex.utterance for ex in load_city(tsv.parent / "landmarks.json", tsv).examples]
    return [u for a in annotate(env, 50, seed=99, templates="B") for u in a.utterances]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=ROOT / "models" / "helsinki")
    ap.add_argument("--env", default="helsinki")
    ap.add_argument("--tsv", type=Path)
    ap.add_argument("--beam", type=int, default=20)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    env = load_environment(args.env)
    service = InstructionService.load(args.model, env, beam=args.beam)
    if service.load_error:
        print(service.load_error, file=sys.stderr)
        return 1
    texts = instructions(env, args.tsv)
    service.answer(texts[0])  # warm-up: first-call allocations and caches
    times, errors = [], 0
    for _ in range(args.repeat):
        for text in texts:
            began = time.perf_counter()
            result = service.answer(text)
            result_to_json(result)
            times.append(1000.0 * (time.perf_counter() - began))
            errors += result["error"] is not None
    times.sort()
    print(f"{len(times)} instructions, beam {args.beam}, model {args.model}: "
          f"p50 {statistics.median(times):.2f} ms, p90 {times[int(0.9 * len(times))]:.2f} ms, "
          f"max {times[-1]:.2f} ms; error results {errors}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
