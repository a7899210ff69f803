"""Parse latency of a trained seq2seq parser on one CPU core (run by hand, prints figures).

    .venv/bin/python bench/bench_parser.py [--model models/cambridge] [--city-dir DIR] [--beam 20]
    .venv/bin/python bench/bench_parser.py --model models/general   # grounded on Cambridge

Times `SemanticParser.parse` on the city's dev-split instructions (unseen in training; a general
parser is grounded to the city's landmarks first, outside the timing), after a
short warm-up, and prints p50 / p90 / p99 / mean milliseconds per instruction: wall-clock, and
the process's CPU time (what one core spends, unaffected by other jobs taking the CPU on a
shared machine).
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch

from ltl_parser_node.data import DEV_FRACTION, DEV_SEED, load_city_dir, split_by_trajectory
from ltl_parser_node.evaluate import city_environment, for_environment
from ltl_parser_node.model import SemanticParser

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "rss2020-osm"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=ROOT / "models" / "cambridge")
    ap.add_argument("--city-dir", type=Path, default=None,
                    help="city data folder (default: ../shared/data/rss2020-osm/<model name>)")
    ap.add_argument("--beam", type=int, default=20)
    ap.add_argument("--limit", type=int, default=300, help="instructions to time")
    args = ap.parse_args()
    torch.set_num_threads(1)
    default_city = DATA / args.model.name
    city_dir = args.city_dir or (default_city if default_city.is_dir() else DATA / "cambridge")
    city = load_city_dir(city_dir)
    parser = for_environment(SemanticParser.load(args.model),
                             city_environment(city_dir / "landmarks.json"))
    _, dev = split_by_trajectory(city.examples, DEV_FRACTION, DEV_SEED)
    texts = [ex.utterance for ex in dev][:args.limit]
    for text in texts[:20]:
        parser.parse(text, beam=args.beam)
    wall, cpu = [], []
    for text in texts:
        start, start_cpu = time.perf_counter(), time.process_time()
        parser.parse(text, beam=args.beam)
        cpu.append((time.process_time() - start_cpu) * 1000.0)
        wall.append((time.perf_counter() - start) * 1000.0)
    print(f"{args.model}: {len(texts)} dev instructions, beam {args.beam}, 1 thread")
    for label, times in (("wall", wall), ("cpu", cpu)):
        times.sort()
        pick = lambda q: times[min(len(times) - 1, int(q * len(times)))]
        print(f"parse latency ms ({label}): p50 {statistics.median(times):.2f}  "
              f"p90 {pick(0.9):.2f}  p99 {pick(0.99):.2f}  mean {statistics.fmean(times):.2f}")


if __name__ == "__main__":
    main()
