"""How many mission-pattern families the general parser reads from phrasings it never saw
(written for this check, not taken from any template or data set), and whether each reading
plans on Helsinki (run by hand, prints one line per phrasing and the count).

    .venv/bin/python bench/family_phrasings.py [--model models/general]
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from ltl_parser_node import patterns as P
from ltl_parser_node.interfaces import InstructionService
from ltl_parser_node.semantics import equivalent
from ltl_planner_node import ltl
from ltl_planner_node.planner import PlanningError, plan
from osm_map_server.environment import Environment, load_environment

ROOT = Path(__file__).resolve().parents[1]
ATENEUM, PORTHANIA, KAISA = "at_ateneum", "at_porthania", "at_kaisa_talo"
KINO = "at_kinopalatsi"

# (instruction, intended formula, whether the planner flies it as a finite mission)
PHRASINGS = [
    ("Could you stop at the Ateneum and at Porthania? Either order works.",
     P.visit([ATENEUM, PORTHANIA]), True),
    ("Make a trip to Kinopalatsi.", P.visit([KINO]), True),
    ("Start by visiting the Ateneum; afterwards head over to Kaisa-talo.",
     P.sequenced_visit([ATENEUM, KAISA]), True),
    ("Go to the Ateneum, then Porthania, then Kaisa-talo, then Kinopalatsi.",
     P.sequenced_visit([ATENEUM, PORTHANIA, KAISA, KINO]), True),
    ("Head to Porthania but never before you have been to the Ateneum.",
     P.ordered_visit([ATENEUM, PORTHANIA]), True),
    ("Visit the Ateneum exactly twice.", P.exactly(ATENEUM, 2), True),
    ("Go to Kinopalatsi at least three times.", P.at_least(KINO, 3), True),
    ("You may go to Porthania, but no more than two times.", P.at_most(PORTHANIA, 2), True),
    ("Whatever you do, stay out of Kaisa-talo.", P.global_avoidance([KAISA]), True),
    ("Don't set foot in Porthania until Kinopalatsi has been visited.",
     P.past_avoidance(PORTHANIA, KINO), True),
    ("Once you have seen the Ateneum, keep away from Porthania for good.",
     P.future_avoidance(ATENEUM, PORTHANIA), True),
    ("Each time you pass the Ateneum, make sure to get to Kaisa-talo later.",
     P.delayed_reaction(ATENEUM, KAISA), True),
    ("Every time you are at Kinopalatsi, go to Porthania straight after.",
     P.prompt_reaction(KINO, PORTHANIA), True),
    ("Stay at the Ateneum until you head to Kinopalatsi.", P.wait(ATENEUM, KINO), True),
    ("Go to Porthania or Kaisa-talo, whichever.", P.choice([PORTHANIA, KAISA]), True),
    ("Fly to Kinopalatsi and land there.", P.end_at(KINO), True),
    ("Keep circling between the Ateneum and Porthania indefinitely.",
     P.patrolling([ATENEUM, PORTHANIA]), False),
    ("From the Ateneum fly to Porthania, then Kaisa-talo, never over Kinopalatsi.",
     ltl.conj(ATENEUM, P.sequenced_visit([PORTHANIA, KAISA]), P.global_avoidance([KINO])), True),
]


@dataclass(frozen=True)
class Reading:
    """How the parser read one instruction."""
    ok: bool  # the reading is equivalent to the intended formula
    planned: bool | None  # its plan satisfies the intended formula; None when not flown
    said: str  # the reading (infix) or the parser's error

    def line(self, text: str) -> str:
        """One row of a phrasing bench's listing: verdict, plan, the text and its reading."""
        planned = "-" if self.planned is None else self.planned
        return f"{'ok ' if self.ok else 'NO '} planned={planned!s:<5} {text}  ->  {self.said}"


def start_cell(env: Environment, start: str | None) -> int:
    """Where a mission starts: the landmark's cell, or the map's home without one."""
    return env.home_cell if start is None else env.landmark(start).cell


def score(service: InstructionService, env: Environment, text: str, intended: ltl.Formula,
          finite: bool, start: str | None) -> Reading:
    """Read `text`; a finite mission read right is also planned from `start`, and its path
    checked against the intended formula (a reading can be equivalent yet plan badly)."""
    result = service.answer(text)
    ok = result["error"] is None and equivalent(result["postfix"], intended)
    planned = None
    if ok and finite:
        try:
            path = plan(env.graph, result["postfix"], start_cell(env, start))
            planned = ltl.accepts(intended, [env.graph.nodes[c]["props"] for c in path.cells])
        except PlanningError:
            planned = False
    return Reading(ok, planned, result["infix"] or result["error"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=ROOT / "models" / "general")
    args = ap.parse_args()
    env = load_environment("helsinki")
    service = InstructionService.load(args.model, env)
    read = flown = 0
    for text, intended, finite in PHRASINGS:
        anchored = text.startswith(("From the Ateneum", "Stay at the Ateneum"))
        reading = score(service, env, text, intended, finite,
                        ATENEUM if anchored else "at_the_lantern_carriers")
        flown += bool(reading.planned)
        read += reading.ok
        print(reading.line(text))
    print(f"read {read}/{len(PHRASINGS)}; planned and satisfying {flown}/"
          f"{sum(f for _, _, f in PHRASINGS)}")


if __name__ == "__main__":
    main()
