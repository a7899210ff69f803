"""ltl-parse: parse English instructions to LTL with a trained model, without ROS.

    ltl-parse [--env helsinki] [--model DIR] "From Ateneum fly to Porthania, avoid Kaisa-talo"
    ltl-parse --env prc --file instructions.txt > results.jsonl

prints the postfix and infix formula, an English read-back, the grounded landmarks, the other
readings and the n-best; ``--json`` prints the /ltl/result JSON instead. Without ``--model`` the
environment's own model is used (models/<env>), else the general one (models/general).
``--file IN`` reads one instruction per line (text, or {"id", "text"} JSON; "-" for stdin) and
writes one /ltl/result JSON line each. A bad instruction exits 1 with the reason on stderr
(with ``--file``: its error result is written and the rest go on; exit 1 if any failed).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from ltl_parser_node.interfaces import DEFAULT_BEAM, InstructionService, model_dir_for
from osm_map_server.locations import FolderNotFound

DEFAULT_ENVIRONMENT = "helsinki"


def format_result(result: dict) -> str:
    """A result as text for a terminal."""
    lines = [f"postfix:   {result['postfix']}", f"infix:     {result['infix']}",
             f"read-back: {result['readback']}",
             f"landmarks: {', '.join(result['landmarks']) or '(none)'}", "n-best:"]
    lines += [f"  {i:2d}. {c['score']:9.4f}  {c['postfix']}"
              for i, c in enumerate(result["nbest"], start=1)]
    if result["alternatives"]:
        lines.insert(4, "ambiguous: yes, a reading that flies otherwise is nearly as likely" if
                     result["ambiguous"] else "other readings:")
        lines[5:5] = [f"  or: {a['readback']}  ({a['score']:.2f})" for a in
                      result["alternatives"]]
    return "\n".join(lines)


def build_service(model: Path | None, environment: str | None, beam: int) -> InstructionService:
    """The model (by default the environment's own, else the general one), with the
    environment's names and aliases. With a model and no environment, the model's own names."""
    env = None
    if environment or model is None:
        from osm_map_server.environment import MapError, load_environment
        name = environment or DEFAULT_ENVIRONMENT
        try:
            env = load_environment(name)
        except MapError as exc:
            return InstructionService.unavailable(f"environment {name!r} failed to load: {exc}")
    try:
        directory = model if model is not None else model_dir_for(env.name)
    except FolderNotFound as exc:
        return InstructionService.unavailable(f"no model for {env.name!r}: {exc}")
    return InstructionService.load(directory, env, beam=beam)


def parse_file(service: InstructionService, lines: Sequence[str]) -> tuple[list[str], int]:
    """One /ltl/result JSON line per non-empty input line, and how many were errors."""
    out, failed = [], 0
    for line in lines:
        if not line.strip():
            continue
        result = service.answer(line.rstrip("\n"))
        failed += result["error"] is not None
        out.append(json.dumps(result, ensure_ascii=False))
    return out, failed


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ltl-parse", description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path,
                        help="trained model directory (default: models/<env>, else "
                             "models/general)")
    parser.add_argument("--env", help="environment whose landmarks are grounded (registry name "
                                      f"or file; default {DEFAULT_ENVIRONMENT}, or with --model "
                                      "the names the model knows)")
    parser.add_argument("--beam", type=int, default=DEFAULT_BEAM, help="beam width / n-best size")
    parser.add_argument("--json", action="store_true", help="print the /ltl/result JSON")
    parser.add_argument("--file", metavar="IN",
                        help="parse every line of IN ('-': stdin), JSON lines out")
    parser.add_argument("instruction", nargs="?",
                        help="the instruction (text or {\"id\", \"text\"} JSON)")
    args = parser.parse_args(argv)
    if args.beam < 1:
        parser.error("--beam must be at least 1")
    if (args.file is None) == (args.instruction is None):
        parser.error("give one instruction or --file IN")
    service = build_service(args.model, args.env, args.beam)
    if args.file is not None:
        try:
            lines = (sys.stdin if args.file == "-" else
                     Path(args.file).open(encoding="utf-8")).readlines()
        except OSError as exc:
            print(f"ltl-parse: cannot read {args.file}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        out, failed = parse_file(service, lines)
        print("\n".join(out))
        return 1 if failed else 0
    result = service.answer(args.instruction)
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
