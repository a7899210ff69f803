"""ltl-parse: parse one English instruction to LTL with a trained model, without ROS.

    ltl-parse --model models/helsinki "From Ateneum fly to Porthania, avoid Kaisa-talo"

prints the postfix and infix formula, an English read-back, the grounded landmarks and the n-best;
``--json`` prints the /ltl/result JSON instead. Bad input exits 1 with the reason on stderr.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from ltl_parser_node.interfaces import DEFAULT_BEAM, InstructionService


def format_result(result: dict) -> str:
    """A result as text for a terminal."""
    lines = [f"postfix:   {result['postfix']}", f"infix:     {result['infix']}",
             f"read-back: {result['readback']}",
             f"landmarks: {', '.join(result['landmarks']) or '(none)'}", "n-best:"]
    lines += [f"  {i:2d}. {c['score']:9.4f}  {c['postfix']}"
              for i, c in enumerate(result["nbest"], start=1)]
    return "\n".join(lines)


def build_service(model: Path, environment: str | None, beam: int) -> InstructionService:
    """The model, with the environment's names and aliases when one is given."""
    env = None
    if environment:
        from osm_map_server.environment import MapError, load_environment
        try:
            env = load_environment(environment)
        except MapError as exc:
            return InstructionService.unavailable(f"environment {environment!r} failed to "
                                                  f"load: {exc}")
    return InstructionService.load(model, env, beam=beam)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ltl-parse", description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True, help="trained model directory")
    parser.add_argument("--env", help="environment for landmark names and aliases (registry "
                                      "name or file); default: names spelled from the model")
    parser.add_argument("--beam", type=int, default=DEFAULT_BEAM, help="beam width / n-best size")
    parser.add_argument("--json", action="store_true", help="print the /ltl/result JSON")
    parser.add_argument("instruction", help="the instruction (text or {\"id\", \"text\"} JSON)")
    args = parser.parse_args(argv)
    if args.beam < 1:
        parser.error("--beam must be at least 1")
    result = build_service(args.model, args.env, args.beam).answer(args.instruction)
    if args.json:
        print(json.dumps(result, ensure_ascii=False, indent=1))
    elif result["error"] is None:
        print(format_result(result))
    if result["error"] is not None:
        print(f"ltl-parse: {result['error']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
