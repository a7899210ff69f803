"""ltl-plan: the cheapest flight on an environment's cell graph for a postfix LTL task, no ROS.

    ltl-plan --env cambridge --formula "at_mit_museum at_middlesex_lounge F & at_bytes ! G &"
    ltl-plan --env helsinki --prefix "G & F a F b" --place a=Ateneum --place b=Kinopalatsi

(``--prefix``: the task in the prefix notation of the Lang2LTL pattern set, its placeholders
given landmarks by ``--place``; propositions may be written there directly too.)
prints the formula in infix, the start, the landmark sequence, the cells and the cost in metres
(``--json``: the same as one JSON object); for a patrol (an infinite-trace task) also the lap
flown again and again and its length. The start is a landmark (name, alias, proposition or
the paper's id), else the environment's home cell. Exit status 0 with a plan; 1 when there is
none or the input is bad, with the reason on stderr.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Sequence

from osm_map_server.environment import Environment, MapError, load_environment

from . import ltl
from .planner import (DEFAULT_CYCLE_WEIGHT, DEFAULT_DEADLINE_S, DEFAULT_MAX_EXPANSIONS,
                      PlanningError, as_formula, plan)


def prefix_task(env: Environment, text: str, places: Sequence[str]) -> ltl.Formula:
    """A task in the Lang2LTL prefix notation, each placeholder given a landmark by a
    "placeholder=landmark" item of `places`; bad input raises PlanningError."""
    placeholders: dict[str, ltl.Formula] = {}
    for item in places:
        placeholder, _, name = item.partition("=")
        if not placeholder.strip() or not name.strip():
            raise PlanningError(f"--place takes PLACEHOLDER=LANDMARK, got {item!r}")
        try:
            placeholders[placeholder.strip()] = env.landmark(name).proposition
        except KeyError as err:
            raise PlanningError(f"--place {placeholder.strip()}: {err.args[0]}") from None
    try:
        return ltl.parse_prefix(text, placeholders)
    except ltl.LTLSyntaxError as err:
        raise PlanningError(f"malformed formula: {err}") from err


def plan_task(env: Environment, postfix: str | ltl.Formula, start: str | None,
              max_expansions: int = DEFAULT_MAX_EXPANSIONS,
              deadline: float | None = DEFAULT_DEADLINE_S,
              cycle_weight: float = DEFAULT_CYCLE_WEIGHT) -> dict[str, Any]:
    """Plan a task (postfix text or a Formula) on an environment: the plan as a dict, or raise
    PlanningError."""
    formula = as_formula(postfix)
    if start is None:
        start_cell = env.home_cell
    else:
        try:
            start_cell = env.landmark(start).cell
        except KeyError as err:
            raise PlanningError(f"start: {err.args[0]}") from None
    found = plan(env.graph, formula, start_cell, max_expansions=max_expansions,
                 deadline=deadline, cycle_weight=cycle_weight)
    return {"env": env.name, "postfix": ltl.to_postfix(formula), "infix": ltl.to_infix(formula),
            "readback": ltl.describe(formula, env.names), "semantics": found.semantics,
            "start": start_cell, "landmarks": found.landmarks, "propositions": found.propositions,
            "cells": found.cells, "cost": round(found.cost, 3), "cycle": found.cycle,
            "cycle_landmarks": found.cycle_landmarks, "cycle_cost": round(found.cycle_cost, 3),
            "error": None}


def format_plan(result: dict[str, Any], env: Environment) -> str:
    """A plan as text for a terminal."""
    start_name = env.graph.nodes[result["start"]].get("landmark")
    start = f"cell {result['start']}" + (f" ({start_name})" if start_name else "")
    return "\n".join([
        f"formula:   {result['infix']}",
        f"read-back: {result['readback']}",
        f"start:     {start}",
        f"landmarks: {' -> '.join(result['landmarks']) or '(none)'}",
        f"cells:     {' '.join(map(str, result['cells']))}",
        f"cost:      {result['cost']:.1f} m over {len(result['cells']) - 1} moves",
    ] + ([f"lap:       {' -> '.join(result['cycle_landmarks']) or '(none)'}, cells "
          f"{' '.join(map(str, result['cycle']))}, {result['cycle_cost']:.1f} m, flown again "
          f"and again"] if result["cycle"] else []))


def _center(text: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LAT,LON, got {text!r}") from None
    return lat, lon


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ltl-plan", description=__doc__.splitlines()[0])
    parser.add_argument("--env", required=True,
                        help="environment: registry name, .osm/.osm.pbf file or landmarks.json")
    task = parser.add_mutually_exclusive_group(required=True)
    task.add_argument("--formula", help="the task, postfix LTL")
    task.add_argument("--prefix", help="the task in the Lang2LTL prefix notation (& F a G ! b)")
    parser.add_argument("--place", action="append", default=[], metavar="PLACEHOLDER=LANDMARK",
                        help="a --prefix placeholder's landmark (repeatable)")
    parser.add_argument("--start", help="start landmark or proposition (default: home cell)")
    parser.add_argument("--json", action="store_true", help="print the plan as JSON")
    parser.add_argument("--center", type=_center, help="LAT,LON of an OSM file's region")
    parser.add_argument("--radius", type=float, help="metres, an OSM file's region")
    parser.add_argument("--max-expansions", type=int, default=DEFAULT_MAX_EXPANSIONS,
                        help="search budget in product states (default %(default)s)")
    parser.add_argument("--deadline", type=float, default=DEFAULT_DEADLINE_S,
                        help="search budget in seconds (default %(default)s)")
    parser.add_argument("--cycle-weight", type=float, default=DEFAULT_CYCLE_WEIGHT,
                        help="a lasso costs prefix + this x one lap (default %(default)s)")
    args = parser.parse_args(argv)
    if args.place and args.prefix is None:
        parser.error("--place names the landmarks of a --prefix task's placeholders")
    try:
        env = load_environment(args.env, center=args.center, radius=args.radius)
        task = args.formula if args.prefix is None else prefix_task(env, args.prefix, args.place)
        result = plan_task(env, task, args.start, args.max_expansions, args.deadline,
                           args.cycle_weight)
    except (MapError, PlanningError) as err:
        if args.json:
            print(json.dumps({"env": args.env, "postfix": args.formula, "prefix": args.prefix,
                              "error": str(err)}))
        print(f"ltl-plan: {err}", file=sys.stderr)
        return 1
    print(json.dumps(result, ensure_ascii=False) if args.json else format_plan(result, env))
    return 0


if __name__ == "__main__":
    sys.exit(main())
