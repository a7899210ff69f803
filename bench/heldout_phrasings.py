"""A held-out set of free human phrasings over the Helsinki map, one mission-pattern family a
row, to measure how well a parser model understands people it was never trained on: how many
rows it reads as the intended formula, and for finite missions whether the plan of its reading
satisfies that formula (run by hand; prints per-family counts and the total).

The rows were written, in the writer's own words, by someone who had not seen the annotator
grammar, the other phrasing benches or any data set, and committed before any model read them.
Grammar writers: do not read the rows or run --rows, or the set stops being held out.

    .venv/bin/python bench/heldout_phrasings.py [--model models/helsinki] [--rows] [--check]

First readings, on 0ea707c: models/helsinki read 75/108, planned and satisfying 65/97;
models/general 56/108 and 49/97.
"""
from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path
from typing import NamedTuple

from family_phrasings import score, start_cell
from ltl_parser_node import patterns as P
from ltl_parser_node.interfaces import InstructionService
from ltl_planner_node import ltl
from ltl_planner_node.planner import PlanningError, plan
from osm_map_server.environment import Environment, load_environment

ROOT = Path(__file__).resolve().parents[1]

ATE, STA, KIVI = "at_ateneum", "at_helsinki_central_railway_station", "at_aleksis_kivi_memorial"
THE, KINO, UNI = "at_finnish_national_theatre", "at_kinopalatsi", "at_university_of_helsinki"
LIB, LAN = "at_the_national_library_of_finland", "at_the_lantern_carriers"
POR, MET, FOS = "at_porthania", "at_metsatalo", "at_kluuvinlahti_fossils"
VANHA, OMA = "at_vanha_ylioppilastalo", "at_omapohja"
CUR, EDEL, KAISA = "at_the_curtain_memorial_to_ida_aalberg", "at_albert_edelfelt", "at_kaisa_talo"

# How a row's text may name each landmark (casefolded substrings): the self-check needs every
# landmark of an intended formula to be said, so that no row asks for a place it never names.
MENTIONS: dict[str, tuple[str, ...]] = {
    ATE: ("ateneum",), STA: ("station", "rautatieasema"), KIVI: ("kivi",),
    THE: ("theatre", "theater", "kansallisteatteri"), KINO: ("kinopalatsi",),
    UNI: ("university", "yliopisto"), LIB: ("library", "kansalliskirjasto"),
    LAN: ("lantern", "lyhdynkantajat"), POR: ("porthania",), MET: ("metsätalo", "metsatalo"),
    FOS: ("fossil",), VANHA: ("vanha", "ylioppilastalo", "old student house"),
    OMA: ("omapohja",), CUR: ("curtain", "aalberg", "esirippu"), EDEL: ("edelfelt",),
    KAISA: ("kaisa",),
}


class Row(NamedTuple):
    family: str
    text: str
    intended: ltl.Formula
    start: str | None  # the landmark the flight starts at; None: the map's home


def _visits_then_land(ps: list[str], end: str) -> ltl.Formula:
    """Every one of ps in any order, then land at end: each one is followed by the landing."""
    return ltl.conj(*(P.landing_route([p, end]) for p in ps))


ROWS: list[Row] = [
    # visit
    Row("visit", "Could you fly over to the Ateneum?", P.visit([ATE]), None),
    Row("visit", "kaisa-talo and porthania, any order is fine", P.visit([KAISA, POR]), None),
    Row("visit", "I need pictures of the Kivi statue, the National Theatre and Kinopalatsi. "
        "Don't care which comes first.", P.visit([KIVI, THE, KINO]), None),
    Row("visit", "Make sure you get to Metsätalo at some point.", P.visit([MET]), None),
    Row("visit", "Swing by the fossils, the Edelfelt statue, Omapohja and the railway station, "
        "whatever order suits you.", P.visit([FOS, EDEL, OMA, STA]), None),
    Row("visit", "would you mind checking on the National Library and the main university "
        "building for me", P.visit([LIB, UNI]), None),
    # sequenced visit
    Row("sequenced visit", "Go to the Ateneum and aftr that head to the station.",
        P.sequenced_visit([ATE, STA]), None),
    Row("sequenced visit", "first porthania then metsätalo then kaisa talo",
        P.sequenced_visit([POR, MET, KAISA]), None),
    Row("sequenced visit", "Fly to Kinopalatsi, but before that stop at the Lantern Carriers.",
        P.sequenced_visit([LAN, KINO]), None),
    Row("sequenced visit", "The theatre has to come first; the Curtain memorial after it.",
        P.sequenced_visit([THE, CUR]), None),
    Row("sequenced visit", "Start with the fossils, then Vanha ylioppilastalo, then the "
        "National Library, then Albert Edelfelt and lastly Omapohja.",
        P.sequenced_visit([FOS, VANHA, LIB, EDEL, OMA]), None),
    Row("sequenced visit", "Please visit the University of Helsinki. Once you're done there, "
        "carry on to the Ateneum, and then pop over to the Kivi memorial.",
        P.sequenced_visit([UNI, ATE, KIVI]), None),
    Row("sequenced visit", "Could you hit Porthania, then the railway station, then Porthania "
        "again?", P.sequenced_visit([POR, STA, POR]), None),
    Row("sequenced visit", "Kaisa-talo, then Kinopalatsi, then the theatre, then the Ateneum, pls",
        P.sequenced_visit([KAISA, KINO, THE, ATE]), None),
    Row("sequenced visit", "Three stops: Metsätalo last, the railway station first, the theatre "
        "in between.", P.sequenced_visit([STA, THE, MET]), None),
    Row("sequenced visit", "Go to the Kivi memorial after the Ateneum, and the Ateneum after "
        "Kaisa-talo.", P.sequenced_visit([KAISA, ATE, KIVI]), None),
    # ordered visit: the order, and no stop reached before the one it follows
    Row("ordered visit", "Go to the station and then the Ateneum, but don't go anywhere near the "
        "Ateneum before you've been to the station.", P.ordered_visit([STA, ATE]), None),
    Row("ordered visit", "Visit Porthania, then Metsätalo. Metsätalo must not be visited before "
        "Porthania.", P.ordered_visit([POR, MET]), None),
    Row("ordered visit", "I want the Kivi memorial, the theatre and Kinopalatsi in that order, "
        "and none of them ahead of its turn.", P.ordered_visit([KIVI, THE, KINO]), None),
    Row("ordered visit", "kaisa-talo first, national library second. dont visit the library "
        "until kaisa-talo is done", P.ordered_visit([KAISA, LIB]), None),
    Row("ordered visit", "Head for Omapohja, then the Edelfelt statue, then the fossils, without "
        "reaching any stop early: the Edelfelt statue only after Omapohja, the fossils only "
        "after the Edelfelt statue.", P.ordered_visit([OMA, EDEL, FOS]), None),
    # strictly ordered visit: ordered, and no stop revisited before the next one
    Row("strictly ordered visit", "Go to the Ateneum, then the station. Don't visit the station "
        "before the Ateneum, and once you leave the Ateneum don't come back to it until you've "
        "reached the station.", P.strictly_ordered_visit([ATE, STA]), None),
    Row("strictly ordered visit", "Porthania then Kaisa-talo, strictly: no Kaisa-talo before "
        "Porthania, and only one pass over Porthania before you reach Kaisa-talo.",
        P.strictly_ordered_visit([POR, KAISA]), None),
    Row("strictly ordered visit", "Fly to the university, the National Library and the Lantern "
        "Carriers in that order. Each one only once on the way to the next, and never one ahead "
        "of its turn.", P.strictly_ordered_visit([UNI, LIB, LAN]), None),
    Row("strictly ordered visit", "metsätalo -> kinopalatsi, no skipping ahead and no doubling "
        "back to metsätalo before kinopalatsi", P.strictly_ordered_visit([MET, KINO]), None),
    Row("strictly ordered visit", "First the theatre, then the Curtain, then the Kivi memorial. "
        "Do not revisit a place before you've got to the next one, and don't get to any of them "
        "out of order.", P.strictly_ordered_visit([THE, CUR, KIVI]), None),
    # patrolling
    Row("patrolling", "Keep going back and forht between the Ateneum and the railway station.",
        P.patrolling([ATE, STA]), None),
    Row("patrolling", "patrol porthania, metsätalo and kaisa-talo over and over",
        P.patrolling([POR, MET, KAISA]), None),
    Row("patrolling", "Circle round to Kinopalatsi forever, please: keep returning to it.",
        P.patrolling([KINO]), None),
    Row("patrolling", "Could you keep an eye on the National Theatre and the Kivi statue by "
        "flying between them again and again, without stopping?", P.patrolling([THE, KIVI]),
        None),
    Row("patrolling", "Repeatedly visit the fossils, Omapohja, the Curtain memorial and Vanha "
        "ylioppilastalo, on an endless loop.", P.patrolling([FOS, OMA, CUR, VANHA]), None),
    # global avoidance
    Row("global avoidance", "Never fly ovr Kinopalatsi.", P.global_avoidance([KINO]), None),
    Row("global avoidance", "stay clear of the railway station at all times",
        P.global_avoidance([STA]), None),
    Row("global avoidance", "Under no circumstances should the drone enter the airspace of the "
        "Ateneum or the National Theatre.", P.global_avoidance([ATE, THE]), None),
    Row("global avoidance", "Keep away from Porthania, Metsätalo and Kaisa-talo the whole flight.",
        P.global_avoidance([POR, MET, KAISA]), None),
    Row("global avoidance", "the lantern carriers are off limits. dont go there",
        P.global_avoidance([LAN]), None),
    # past avoidance: not the first until the second has been visited
    Row("past avoidance", "Don't go to the Ateneum until you've been to the station.",
        P.past_avoidance(ATE, STA), None),
    Row("past avoidance", "Avoid Kaisa-talo until you have visited Porthania.",
        P.past_avoidance(KAISA, POR), None),
    Row("past avoidance", "Kinopalatsi is off limits until after you've passed the Kivi memorial.",
        P.past_avoidance(KINO, KIVI), None),
    Row("past avoidance", "Before reaching the National Library, stay out of Metsätalo.",
        P.past_avoidance(MET, LIB), None),
    Row("past avoidance", "no omapohja till youve checked the fossils",
        P.past_avoidance(OMA, FOS), None),
    # future avoidance: once at the first, never at the second
    Row("future avoidance", "After you have visited the Ateneum, never go to the railway station.",
        P.future_avoidance(ATE, STA), None),
    Row("future avoidance", "once youre at porthania, stay away from kaisa-talo from then on",
        P.future_avoidance(POR, KAISA), None),
    Row("future avoidance", "If you pass the theatre, don't fly over Kinopalatsi at any point "
        "afterwards.", P.future_avoidance(THE, KINO), None),
    Row("future avoidance", "The Curtain memorial must not be visited once the drone has been to "
        "the National Library.", P.future_avoidance(LIB, CUR), None),
    Row("future avoidance", "Having been to Metsätalo, you may not go to the Edelfelt statue any "
        "more.", P.future_avoidance(MET, EDEL), None),
    # at least n visits
    Row("at least", "Visit the Ateneum at least twice.", P.at_least(ATE, 2), None),
    Row("at least", "go to kaisa-talo three or more times", P.at_least(KAISA, 3), None),
    Row("at least", "I want you to pass over the station no fewer than 2 times.",
        P.at_least(STA, 2), None),
    Row("at least", "Fly over Porthania at least once.", P.at_least(POR, 1), None),
    Row("at least", "Make a minimum of four separate visits to the Kivi memorial, leaving it in "
        "between.", P.at_least(KIVI, 4), None),
    # at most n visits
    Row("at most", "Don't fly over Kinopalatsi more than once.", P.at_most(KINO, 1), None),
    Row("at most", "you can pass the theatre at most twice", P.at_most(THE, 2), None),
    Row("at most", "Don't visit the National Library more than three times.",
        P.at_most(LIB, 3), None),
    Row("at most", "Metsätalo: two visits max.", P.at_most(MET, 2), None),
    Row("at most", "Please limit yourself to a single pass over the Ateneum, at most.",
        P.at_most(ATE, 1), None),
    # exactly n visits
    Row("exactly", "Visit the Ateneum exactly twice.", P.exactly(ATE, 2), None),
    Row("exactly", "go to porthania exactly once, no more, no less", P.exactly(POR, 1), None),
    Row("exactly", "The station should be visited precisely three times.",
        P.exactly(STA, 3), None),
    Row("exactly", "Fly over Kaisa-talo two times and not a third.", P.exactly(KAISA, 2), None),
    Row("exactly", "I need exactly 4 separate passes over the fossils.", P.exactly(FOS, 4), None),
    # delayed reaction: every time at the first, the second some time later
    Row("delayed reaction", "Whenever you pass the Ateneum, go to the station afterwards.",
        P.delayed_reaction(ATE, STA), None),
    Row("delayed reaction", "every time you visit porthania, make sure you get to kaisa-talo at "
        "some point after", P.delayed_reaction(POR, KAISA), None),
    Row("delayed reaction", "Each time you fly over Kinopalatsi, sooner or later visit the Kivi "
        "memorial.", P.delayed_reaction(KINO, KIVI), None),
    Row("delayed reaction", "Any visit to the National Theatre has to be followed, sooner or "
        "later, by one to the Curtain memorial.", P.delayed_reaction(THE, CUR), None),
    Row("delayed reaction", "After each stop at Metsätalo, head to the National Library "
        "eventually.", P.delayed_reaction(MET, LIB), None),
    # prompt reaction: every time at the first, at the second right next
    Row("prompt reaction", "Each time you reach the National Theatre, go directly to Omapohja "
        "next.", P.prompt_reaction(THE, OMA), None),
    Row("prompt reaction", "whenever you're at omapohja, the very next place must be the theatre",
        P.prompt_reaction(OMA, THE), None),
    Row("prompt reaction", "After any visit to the Ateneum, fly immediately to the railway "
        "station.", P.prompt_reaction(ATE, STA), None),
    Row("prompt reaction", "Straight from Porthania to Kaisa-talo every time, no detours.",
        P.prompt_reaction(POR, KAISA), None),
    Row("prompt reaction", "Whenever the drone is over Kinopalatsi, its next position has to be "
        "the Kivi memorial.", P.prompt_reaction(KINO, KIVI), None),
    # bound delay: at the second right after the first, and at no other time
    Row("bound delay", "Go to Omapohja right after the theatre every time, and never to Omapohja "
        "at any other moment.", P.bound_delay(THE, OMA), None),
    Row("bound delay", "Every time you leave Omapohja, go straight to the theatre, and only ever "
        "arrive at the theatre straight from Omapohja.", P.bound_delay(OMA, THE), None),
    Row("bound delay", "Every visit to the Ateneum is followed immediately by the railway "
        "station, and the station is visited at no other time.", P.bound_delay(ATE, STA), None),
    Row("bound delay", "kaisa-talo only directly after porthania, and directly after porthania "
        "always kaisa-talo", P.bound_delay(POR, KAISA), None),
    Row("bound delay", "Whenever you're at the Kivi memorial the next stop is Kinopalatsi, and "
        "you only reach Kinopalatsi that way.", P.bound_delay(KIVI, KINO), None),
    # wait: stay at the first until the second (only the theatre and Omapohja touch on the map)
    Row("wait", "Stay at the National Theatre until you reach Omapohja.", P.wait(THE, OMA), THE),
    Row("wait", "hover over omapohja till you get to the theatre", P.wait(OMA, THE), OMA),
    Row("wait", "Remain above the Finnish National Theatre, and don't leave it until you move on "
        "to Omapohja.", P.wait(THE, OMA), THE),
    Row("wait", "Stay put over Omapohja until it's time to cross over to the theatre.",
        P.wait(OMA, THE), OMA),
    Row("wait", "Loiter at the theatre until you make it to Omapohja.", P.wait(THE, OMA), THE),
    # choice
    Row("choice", "Go to the Ateneum or the railway station.", P.choice([ATE, STA]), None),
    Row("choice", "either porthania or metsätalo, your pick", P.choice([POR, MET]), None),
    Row("choice", "Fly to one of Kaisa-talo, the National Library or the university main "
        "building; any one will do.", P.choice([KAISA, LIB, UNI]), None),
    Row("choice", "Can you get to Kinopalatsi or, if that's easier, the Lantern Carriers?",
        P.choice([KINO, LAN]), None),
    Row("choice", "Visit the fossils, the Edelfelt statue or Omapohja; one of them is enough.",
        P.choice([FOS, EDEL, OMA]), None),
    # end at: land there, alone or as the last stop of a route
    Row("end at", "Land at the Ateneum.", P.end_at(ATE), None),
    Row("end at", "finish the flight at kaisa-talo", P.end_at(KAISA), None),
    Row("end at", "The mission should end over the railway station.", P.end_at(STA), None),
    Row("end at", "Put it down at the National Theatre when you're done.", P.end_at(THE), None),
    Row("end at", "Fly to Porthania and then to Metsätalo, and land there.",
        P.landing_route([POR, MET]), None),
    Row("end at", "Finish at the Kivi memorial; on the way, stop at Kinopalatsi and then at the "
        "Curtain memorial.", P.landing_route([KINO, CUR, KIVI]), None),
    Row("end at", "End up at the National Library, but first see the fossils, then Omapohja, "
        "then Vanha ylioppilastalo.", P.landing_route([FOS, OMA, VANHA, LIB]), None),
    # stay: the flight starts there and never leaves
    Row("stay", "Don't leave the Ateneum.", P.stay(ATE), ATE),
    Row("stay", "remain within the railway station the whole time", P.stay(STA), STA),
    Row("stay", "Stay over Kaisa-talo for the entire flight.", P.stay(KAISA), KAISA),
    Row("stay", "You must not leave Porthania at any point.", P.stay(POR), POR),
    Row("stay", "keep inside the Lantern Carriers' area, never step out", P.stay(LAN), LAN),
    # combinations: a start, an avoidance or a count with a visit or a route
    Row("combination", "From the Ateneum, go to the station and then Kinopalatsi.",
        ltl.conj(ATE, P.sequenced_visit([STA, KINO])), ATE),
    Row("combination", "Visit Porthania then Kaisa-talo, and never cross over Metsätalo.",
        ltl.conj(P.sequenced_visit([POR, KAISA]), P.global_avoidance([MET])), None),
    Row("combination", "Starting at the National Theatre, fly to the Kivi memorial and land at "
        "the Ateneum.", ltl.conj(THE, P.landing_route([KIVI, ATE])), THE),
    Row("combination", "Go to the railway station and the National Library in any order, then "
        "land at Kaisa-talo.", _visits_then_land([STA, LIB], KAISA), None),
    Row("combination", "Head to the university, avoiding both the Ateneum and "
        "Kinopalatsi.", ltl.conj(P.visit([UNI]), P.global_avoidance([ATE, KINO])), None),
    Row("combination", "Go to Metsätalo, but don't pass over Porthania more than once.",
        ltl.conj(P.visit([MET]), P.at_most(POR, 1)), None),
    Row("combination", "Begin at Omapohja, call at the fossils and the Edelfelt statue in "
        "whichever order, and stay away from the theatre.",
        ltl.conj(OMA, P.visit([FOS, EDEL]), P.global_avoidance([THE])), OMA),
    Row("combination", "Fly to Kinopalatsi and then the Curtain memorial. Don't visit the Curtain "
        "before Kinopalatsi. Never go over the station.",
        ltl.conj(P.ordered_visit([KINO, CUR]), P.global_avoidance([STA])), None),
    Row("combination", "Go to the Lantern Carriers or the Ateneum, then finish at the National "
        "Library.", ltl.disj(P.landing_route([LAN, LIB]), P.landing_route([ATE, LIB])), None),
    Row("combination", "Take off from Kaisa-talo and keep patrolling between Porthania and the "
        "university.", ltl.conj(KAISA, P.patrolling([POR, UNI])), KAISA),
]


def finite(row: Row) -> bool:
    """Whether the planner flies the row's mission as a path (a path can be checked)."""
    return ltl.semantics(row.intended) == ltl.FINITE


def bad_row(env: Environment, row: Row) -> str | None:
    """Why a row cannot measure anything (None when it can): a formula that does not round-trip
    through postfix, names a place the map lacks or the text never says, or cannot be flown."""
    # The parser answers in postfix, so the intended formula must say the same thing there.
    if ltl.simplify(ltl.parse_postfix(ltl.to_postfix(row.intended))) != ltl.simplify(
            row.intended):
        return "the intended formula does not round-trip through postfix"
    props = ltl.propositions(row.intended) | ({row.start} if row.start else set())
    unknown = props - set(env.names)
    if unknown:
        return f"not Helsinki propositions: {sorted(unknown)}"
    unsaid = [p for p in props if not any(m in row.text.casefold() for m in MENTIONS[p])]
    if unsaid:
        return f"the text does not name {sorted(unsaid)}"
    if finite(row):
        try:
            plan(env.graph, row.intended, start_cell(env, row.start))
        except PlanningError as exc:
            return f"the intended formula does not plan: {exc}"
    return None


def self_check(env: Environment) -> None:
    """Stop before scoring when any row is bad: a wrong row would mismeasure every model."""
    bad = [(row.text, why) for row in ROWS if (why := bad_row(env, row)) is not None]
    if bad:
        raise SystemExit("bad held-out rows:\n" + "\n".join(f"  {t!r}: {w}" for t, w in bad))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=ROOT / "models" / "general")
    ap.add_argument("--rows", action="store_true",
                    help="print every row with its reading (grammar writers: never)")
    ap.add_argument("--check", action="store_true",
                    help="only check the rows (no model is loaded): after editing a row")
    args = ap.parse_args()
    env = load_environment("helsinki")
    self_check(env)
    if args.check:
        print(f"{len(ROWS)} rows pass the self-check")
        return
    service = InstructionService.load(args.model, env)
    total: Counter[str] = Counter()
    read: Counter[str] = Counter()
    flights: Counter[str] = Counter()
    flown: Counter[str] = Counter()
    for row in ROWS:
        reading = score(service, env, row.text, row.intended, finite(row), row.start)
        total[row.family] += 1
        read[row.family] += reading.ok
        flights[row.family] += finite(row)
        flown[row.family] += bool(reading.planned)
        if args.rows:
            print(reading.line(f"[{row.family}] {row.text}"))
    for family in total:
        print(f"{family:<24} read {read[family]:>2}/{total[family]:<2}  planned and satisfying "
              f"{flown[family]}/{flights[family]}")
    print(f"{'total':<24} read {sum(read.values())}/{len(ROWS)}  planned and satisfying "
          f"{sum(flown.values())}/{sum(flights.values())}")


if __name__ == "__main__":
    main()
