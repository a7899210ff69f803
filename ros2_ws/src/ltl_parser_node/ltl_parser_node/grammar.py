"""English for the mission patterns: how people ask for each family of `patterns`.

Written from English usage and the pattern catalogue's own descriptions (Menghi et al.), never
from an evaluation set. Each family has phrasings in several shapes: imperative, passive
("X must be avoided"), negated ("do not go to B before A"), with the order said forwards or
backwards ("B after A", "before B, go to A"), lists of one to five landmarks, counts in words or
digits. Slots: {a} {b} landmarks, {L} a list joined with "and", {O} one joined with "or", {S}
the landmarks as a sequence ("A, then B, then C"), {C} a bare comma list ("A, B, C"), {n} a
count ("twice", "3 times"), and for an order said pair by pair {N} what must not come early
("B before A or C before B") and {R} what must not come back early ("A again before B or B
again before C").

A list of three or more is also said in another order than it is flown (`REORDERED`), as people
do when they think of the goal first or remember a stop late: back to front ({B}: "C, before
that B, before that A"), the last stop first ({z} the last, {H} the stops before it as a
sequence: "visit C last, and before it A, then B"), the first stop named last ({T} the stops
after the first as a sequence: "go to B, then C, but start with A"), one stop put in between
({I} the sequence without the stop {m}, which comes between {p} and {q}: "go to A then C, and
stop at B between A and C"), and the order as a chain said back to front ({Q} "C only after B,
and B only after A", {K} "C before B or B before A", {P} "C after B, and B after A").

A list of places said with no verb ("Porthania, Kinopalatsi, Ateneum", "A and B", "A, then B")
is a route: each place visited, in the order said (`sequenced_visit`). That is how a person
reads out stops to a driver; it is never an avoidance, which English always says with a word
("avoid", "never", "off limits"), and not a patrol, which needs "keep", "again" or "forever".
Such bare lists are phrasings of the sequence families only, so that the trajectories teach that
one reading.

`Phrasing.utterance` renders one intent; the surface noise (openers, closers, case, articles,
typos in names) comes from `annotate.Phraser`, which also writes landmark names.
"""
from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Callable, Sequence

COUNT_WORDS = {1: ("once", "one time", "1 time", "a single time"),
               2: ("twice", "two times", "2 times"),
               3: ("three times", "3 times", "thrice"),
               4: ("four times", "4 times"),
               5: ("five times", "5 times")}

VISIT_VERBS = ("visit", "go to", "fly to", "head to", "reach", "make it to", "head over to",
               "cruise to", "move to", "make your way to", "stop by", "go over to",
               "proceed to", "arrive at", "pass through", "drop by", "check out", "go see")
"""Neither these nor any phrasing here says a clause of `annotate.TEMPLATES["B"]` ("get to",
"travel to", "navigate to" are its first moves): set B is the held-out check of the models
trained on this grammar (tests/test_patterns.py guards it)."""

TEMPLATES: dict[str, tuple[str, ...]] = {
    "visit": (
        "{v} {L}", "{v} {L} in any order", "{v} {L} in whatever order you like",
        "make sure to {v} {L}", "{v} each of {L}", "{v} all of {L}",
        "eventually {v} {L}", "at some point {v} {L}", "{L} must be visited",
        "{L} should all be visited", "{L} have to be visited at some point",
        "don't forget to {v} {L}", "do not finish without visiting {L}",
        "the order does not matter, just {v} {L}", "I want you to {v} {L}",
        "your task is to {v} {L}", "{v} {L}, order doesn't matter",
        "you need to {v} {L} at least once", "{v} {L} in no particular order",
        "be sure that {L} are all visited", "{v} {L} at any point",
        "go and visit {L}", "{L} need to be visited in any order",
        "stop at {L}; any order is fine", "{v} {L}, in any order you like",
        "{v} {L}, the order is up to you", "it does not matter which comes first, {v} {L}",
        "{v} {L}, whatever order suits you", "all of {L} need a visit, in any order",
    ),
    "visit2": (
        "stop at {a} and at {b}, in either order", "{v} {a} and {b}, starting with either",
        "{v} both {a} and {b}; you pick which one first", "{v} {a} and {b}, either one first",
        "could you {v} {a} and also {b}? the order doesn't matter",
        "{v} {b} and {a}, in whichever order you like",
        "{a} and {b} both need a visit, in either order",
    ),
    "visit1": (
        "{v} {a}", "eventually {v} {a}", "{a} must be visited", "{v} {a} at some point",
        "make sure you {v} {a}", "your goal is to {v} {a}", "find your way to {a}",
        "{a} should be visited", "don't forget to {v} {a}", "I need you at {a} at some point",
        "{v} {a} eventually", "get yourself to {a}", "you have to {v} {a}",
        "{a} is where you need to go", "do not skip {a}", "go visit {a}",
    ),
    "sequenced_visit": (
        "{v} {S}", "{v} {S} in this order", "{v} {S}, in that order",
        "first {v} {S}", "{v} {L} in order", "{v} {L} one after the other",
        "{v} {L} sequentially", "{v} {L} in the order given",
        "{S} must be visited in this order", "visit {L}, in that sequence",
        "start with {S}", "your route is {S}", "I want you to {v} {S}",
        "{v} {S}. the order matters", "go to {S}, you may pass other places on the way",
    ),
    "sequenced_visit2": (
        "{v} {b} after {a}", "{v} {b} after visiting {a}", "after visiting {a}, {v} {b}",
        "once you have visited {a}, {v} {b}", "before going to {b}, {v} {a}",
        "before {b}, {v} {a}", "{v} {a} before {b}", "{v} {b} via {a}",
        "go through {a} to {b}", "{v} {b} by way of {a}", "pass {a} on the way to {b}",
        "stop at {a} on your way to {b}", "{v} {a} first and {b} later",
        "{v} {a}, and at some later point {b}", "after {a}, go on to {b}",
        "{b} must be visited after {a}", "{a} must be visited before {b}",
        "go to {b}, but first visit {a}", "visit {b}, but visit {a} first",
        "when you are done at {a}, {v} {b}", "{v} {a} and afterwards {b}",
        "head to {b} through {a}", "reach {b} after you have been to {a}",
        "{v} {b} but first {v} {a}", "{v} {b}, but before that {v} {a}",
        "{v} {b}; first, though, {v} {a}", "{v} {b} after first visiting {a}",
        "before you {v} {b}, {v} {a}", "{v} {a} on your way to {b}",
        "{v} {b}, stopping at {a} first", "{v} {b} but go to {a} before that",
        "before setting off for {b}, stop at {a}",
        "{v} {b} after {a}, other places are fine too", "{v} {b} later, having been to {a}",
        "once you have arrived at {a}, carry on to {b}", "after your stop at {a}, {v} {b}",
        "before you reach {b}, make a stop at {a}",
        # "once" said of a sequence as often as of an avoid-until or an order ("only once you
        # have visited B may you go to A"): with two such phrasings of 43, "once" was said of
        # an until four times as often, and the from-scratch runs read "once you are at A,
        # get to B" as `!a U b` (session 15)
        "once you arrive at {a}, {v} {b}", "as soon as you have reached {a}, {v} {b}",
        "once {a} is behind you, {v} {b}", "{v} {b} once you have stopped at {a}",
        "once you have made it to {a}, {v} {b} next", "when you reach {a}, {v} {b}",
        "{v} {a}, and once you have been there, go on to {b}",
        "the moment you have been to {a}, {v} {b}", "once you have passed {a}, {v} {b}",
        "once you're done with {a}, {v} {b}", "{v} {b} once you have visited {a}",
        "once {a} is done, {v} {b}", "{v} {a}; once that is done, {v} {b}",
        "once you have checked in at {a}, {v} {b}", "{v} {b}, once you have been by {a}",
        "once you've seen {a}, {v} {b}",
    ),
    "ordered_visit": (
        "{v} {S}, and do not visit any of them before the one listed before it",
        "{v} {S} in this order, never visiting one before the previous one",
        "{v} {L} strictly in that order, no place before the one before it",
        "{v} {S}; none of them may be visited before its predecessor",
        "{v} {S} in exactly this order, without going to a later one early",
        "{v} {S}, never reaching one before the one ahead of it in the list",
        "{v} {S}; you must not go to any of them before its turn",
        "{v} {L} in that order, and do not go to a later one before an earlier one",
        "{v} {S}, and don't skip ahead to a later place before an earlier one",
        "{v} {S} without visiting any place before its turn",
        "{v} {S}. do not visit a place before the one that comes before it",
        "{v} {S}, never out of order", "in this order and never out of turn, {v} {S}",
        "{v} {S}, and make sure none is reached before the one listed before it",
        "{v} {S}, and do not visit {N}", "{v} {S}; never visit {N}",
        "{v} {L} in order: don't go to {N}", "do not visit {N}, and {v} {S}",
        "{v} {S}, and you must not reach {N}",
        "{v} {S}, and do not go to any of them before the one ahead of it has been visited",
        "{v} {L} in this order, each one only after the one before it",
        "{v} {S}. no place may be visited until the previous one has been",
        "{v} {S}, with none of them reached ahead of its turn",
        "{v} {S}; don't go to a place before you have been to the one listed before it",
        "{v} {S} and never arrive at one before its predecessor",
        "{v} {S}; each of them is off limits until the one before it has been visited",
        "{v} {S}, and keep away from each place until you have been to the one before it",
        "{S} must be visited in this order, and none may be reached before the one preceding it",
        "{v} {S}; no place may come before the one that precedes it in the list",
        "{v} {S}, but not one of them before its turn",
        "{v} {S}; you may only go on to a place once the previous one is done",
        "{v} {S}, and don't get to any of them ahead of the one before it",
        "in the order {S}, {v} each, never reaching a later one first",
    ),
    "ordered_visit2": (
        "{v} {b}, but not before {a}", "{v} {b}, but only after {a}",
        "{v} {a} and {b}, but do not visit {b} before {a}",
        "go to {b}, but don't go there until you have visited {a}",
        "visit {b} only after visiting {a}, and do visit {b}",
        "do not visit {b} before {a}, and make sure to visit {b}",
        "{v} {a} then {b}, and never {b} before {a}",
        "{b} must be visited, but only once {a} has been visited",
        "reach {b} after {a}, never {b} first",
        "first {a}, then {b}; do not go to {b} first",
        "{v} {b}, though not until {a} has been reached",
        "you must go to {b}, and you may only go there after {a}",
        "{v} {a} before {b}, and not {b} before {a}",
        "only after you reach {a} may you go to {b}, and you must go to {b}",
        "{v} {b} but not before you have visited {a}",
        "{v} {b}, but not until you have been to {a}",
        "{v} {b} only after you have been to {a}", "{v} {b} only once {a} is done, and not before",
        "{v} {b}, but {a} has to come first and {b} must not be reached before it",
        "{v} {a} and then {b}, and do not reach {b} before {a}",
        "{b} must not be visited before {a}, but it must be visited",
        "{v} {b}, though never before {a}", "{v} {b} but never ahead of {a}",
        "don't go to {b} until you have reached {a}, and then go to {b}",
        "{v} {a}, then {b}; {b} must not come first",
        "you may reach {b} only after {a}; make sure you reach it",
        "{v} {b} after {a} and not a moment before",
        "{v} {a} and {b}, {a} first and not {b} before it",
        "do not go to {b} until {a} has been visited, and then do go to {b}",
        "{v} {b} no sooner than after {a}",
        "{b} is only allowed after {a}, and {b} must be reached",
        "{v} {a} first; {b} has to wait until {a} is done",
        "{v} {b} once {a} has been reached, never earlier",
        "{a} must come before {b}, and {b} must be visited",
        "{v} {b}, but {a} must come before it", "not {b} until {a}, then {b}",
        "{b} is off limits until {a} has been visited; {v} {b} after that",
        "keep away from {b} until you have been to {a}, then {v} {b}",
        "{b} may not be visited until {a} has been, but {b} must be visited",
        "never {v} {b} before {a}, but do {v} {b}", "{v} {a}, and only then {b}",
        "{v} {b} at some point, but only after reaching {a}",
        "hold off on {b} until after {a}, then {v} {b}",
        "{b} is not to be visited before {a}, and it must be visited",
        "{v} {b}; you must not get there before {a}",
        "{a} has to precede {b}, and {b} has to be reached",
        "{v} {b}, not earlier than {a}", "{b} comes only after {a}, and {b} must come",
        "do not reach {b} until {a} is behind you, and then {v} {b}",
        "{v} {b}, as long as {a} comes first", "{v} {b}, but save it for after {a}",
        "{v} {b}, provided you have already been to {a}",
        "{v} {b} after {a} is done, and not any earlier",
        "{v} {b}, but only once {a} is done", "{v} {b} only after {a}",
        "only after {a} may you {v} {b}, and do go there",
        "{b} has to wait until you've been to {a}",
        "{b} is to be visited only after {a} has been", "{b} may only be reached once {a} has been",
        "{v} {b}, though not before you have visited {a}", "{v} {b} only after visiting {a}",
        "{v} {b}, just not ahead of {a}", "leave {b} until after {a}, then {v} it",
        "{b} should not be visited until {a} has been, and then it should be",
        "{v} {b}; you are only allowed there once {a} is done",
    ),
    "strictly_ordered_visit": (
        "{v} {S}, visiting each only once before moving on to the next",
        "{v} {S} in strict order, without returning to a place before reaching the next",
        "{v} {S} strictly in this order and do not revisit any of them before the next one",
        "{v} {L} in strict sequence, each exactly once before the next",
        "go to {S}, never going back to a place before you reach the next one",
        "{v} {S} in this order, each a single time before the next",
        "{v} {S}, each only once and in that order",
        "{v} {S} in order, visiting each place one time only before moving on",
        "{v} {S}; do not go back to a place before reaching the next one",
        "{v} {S} in strict order with no repeat visits before the next stop",
        "{v} {S}, not returning to any of them before you get to the next one",
        "{v} {S} in this exact order, never visiting a place twice before moving on",
        "{v} {S}, and do not visit {N} or {R}", "{v} {S} without visiting {R}",
        "{v} {S} in order, never visiting {N}, and never {R}",
        "{v} {S}, each once and in that order, never going back to one you have left before "
        "reaching the next",
        "{v} {S} in strict order: once you leave a place, do not return to it before the next one",
        "{v} {S}, never revisiting a place before moving on and never skipping ahead",
        "{v} {S} in order, and after leaving each one don't come back to it until you reach "
        "the next",
        "{v} {S} in that order, one stay at each, with no return before the next stop",
        "{v} {S}, never returning to a place you have left before getting to the next",
        "{v} {S} in strict order; never go back to one you have already left until the next "
        "is reached",
        "{v} {S}, one visit each before the next and no going back",
        "{v} {S} in this order, each place only once before moving on, and none early",
        "{v} {S}; after leaving a place, don't return to it before reaching the next one",
        "{v} {S} without doubling back to a place before the next one",
        "{v} {S} in sequence, with a single visit to each before the next and none out of turn",
        "{S} must be visited in strict order, each left for good before the next",
    ),
    "strictly_ordered_visit2": (
        "{v} {a} once, then {b}", "{v} {a} only once before {b}",
        "{v} {a} and then {b}, without returning to {a} before {b}",
        "{v} {a} exactly once before going to {b}, and never {b} before {a}",
        "go to {a} a single time and then to {b}", "{v} {a} strictly before {b}, only once",
        "{v} {a}, then {b}; do not go back to {a} before {b}",
        "first {a} just once, then {b}, and {b} not before {a}",
        "{v} {a} exactly once and then {b}", "{v} {a} a single time, then go on to {b}",
        "{v} {a} then {b}, without going back to {a} in between",
        "{v} {a} just one time before {b}, and {b} not before {a}",
        "{v} {a} and then {b}; visit {a} only once before {b}",
        "{v} {b} after one visit to {a}, not returning to {a} before {b}",
        "{v} {a} and then {b}; once you leave {a}, do not go back there before {b}",
        "{v} {a} a single time and then {b}, never {b} before {a}",
        "{v} {a} then {b}, with just one visit to {a} before {b}",
        "go to {b} after {a}, without going to {b} first or returning to {a} in between",
        "{v} {a}, leave it, and go on to {b} without coming back to {a} first",
        "{v} {a} and then {b}, and never return to {a} before {b}",
        "{v} {a}, then {b}; after leaving {a}, do not come back to it until {b} is reached",
        "visit {a} one time, leave, and go to {b} without returning to {a}",
        "{v} {a} only once, then {b}, never {b} first",
        "{a} must come before {b} and be visited only once before it",
        "do not go back to {a} before you reach {b}; {v} {a} first, then {b}",
        "{v} {b} only after a single visit to {a}, with no return to {a} in between",
        "{a} is visited once and left for good before {b}, and {b} never before {a}",
        "{v} {b}, but only after one visit to {a}, without going back to {a} in between",
        "{b} has to wait until {a} has been visited, just once, and left",
        "before {b}, visit {a} a single time, and do not go to {b} first",
        "{b} is to be visited only after a single visit to {a}, with no return to {a} first",
    ),
    "patrolling": (
        "keep visiting {L}", "{v} {L} infinitely often", "patrol {L}", "patrol between {L}",
        "{v} {L} repeatedly", "continuously {v} {L}", "keep going to {L} forever",
        "never stop visiting {L}", "{L} must be visited again and again",
        "make rounds between {L}", "circle between {L} forever", "loop through {L}",
        "regularly {v} {L}", "{v} {L} over and over", "keep patrolling {L}",
        "monitor {L} continuously by visiting them", "cycle through {L} endlessly",
        "{v} {L} forever", "keep moving between {L}", "{L} should be visited infinitely often",
        "go back and forth between {L}", "keep flying between {L}", "shuttle between {L}",
        "keep on visiting {L} without end", "visit {L} again and again forever",
        "{v} {L} again and again", "repeatedly {v} each of {L}", "forever {v} {L}",
        "{v} {L} without ever stopping", "keep on going to {L} again and again",
        "go around {L} again and again", "{v} {L} endlessly", "{v} {L} and repeat forever",
        "{v} {L} over and over again", "{L} must be visited over and over",
        "make endless rounds of {L}", "keep returning to {L}",
    ),
    "global_avoidance": (
        "avoid {L}", "never go to {L}", "stay away from {L}", "do not visit {L}",
        "{L} must be avoided", "{L} should never be visited", "you can't go to {L}",
        "keep out of {L}", "don't go near {L}", "never enter {L}", "{L} are off limits",
        "under no circumstances go to {L}", "at no point visit {L}", "always avoid {L}",
        "stay clear of {L} at all times", "you are not allowed to visit {L}",
        "{L} are forbidden", "steer clear of {L}", "do not ever go to {L}",
        "keep away from {L}", "never visit {O}", "do not go to {O}", "you cannot visit {L}",
        "make sure you never reach {L}", "avoid going to {L} at all costs",
        "{L} must not be visited", "you must never go to {L}", "don't fly over {L}",
        "never pass through {L}", "avoid {L} the whole time",
    ),
    "choice": (
        "{v} {O}", "{v} either {O}", "{v} one of {L}", "{v} at least one of {L}",
        "any one of {L} is fine, {v} it", "{v} {a}, or alternatively {b}",
        "{v} {O}, whichever you like", "pick one of {L} and {v} it",
        "either {O} must be visited", "{v} {O}, it does not matter which",
        "{v} {O}, your choice",
        "you can choose: {O}", "either {O} is fine", "{v} whichever of {L} you prefer",
        "any one of {L} will do", "{v} {O}; you decide which", "one of {L}, your pick",
        "{v} {O} - it is up to you which",
        "you may pick {O}, just one of them", "whichever of {L} is easier, {v} it",
    ),
    "end_at": (
        "land at {a}", "end at {a}", "finish at {a}", "{v} {a} and stay there",
        "your final destination is {a}", "end up at {a}", "terminate at {a}",
        "{v} {a} and land there", "come to rest at {a}", "end the mission at {a}",
        "fly to {a} and land", "{v} {a} and stop there", "make {a} your last stop",
        "finish your flight at {a}", "land on {a}",
    ),
    "stay": (
        "stay at {a}", "remain within {a}", "don't leave {a}", "never leave {a}",
        "always be at {a}", "stay inside {a} the whole time", "remain at {a} at all times",
        "you must not leave {a}", "hold your position at {a}", "keep to {a}",
        "stay in {a} forever", "do not go anywhere outside {a}", "always stay at {a}",
        "remain in {a}", "{a} is where you must stay",
    ),
    "lower_restricted_avoidance": (
        "{v} {a} at least {n}", "go to {a} no fewer than {n}", "{v} {a} {n} or more",
        "{a} must be visited at least {n}", "{v} {a} a minimum of {n}",
        "don't visit {a} fewer than {n}", "you have to go to {a} at least {n}",
        "pass through {a} not less than {n}", "{v} {a} at the very least {n}",
        "make sure {a} is visited at least {n}", "{v} {a} no less than {n}",
        "you must {v} {a} at least {n}", "{v} {a} not fewer than {n}",
        "{a} needs to be visited a minimum of {n}", "{v} {a} {n} at a minimum",
        "{v} {a} {n}, or more if you like", "{v} {a} {n} or more often",
        "{a} has to be visited {n} or more", "{v} {a} at least {n}, more is fine",
    ),
    "upper_restricted_avoidance": (
        "{v} {a} at most {n}", "do not visit {a} more than {n}", "go to {a} no more than {n}",
        "you may visit {a} up to {n}", "{a} can be visited at most {n}",
        "never go to {a} more than {n}", "{v} {a} {n} at the most",
        "don't go to {a} over {n}", "{a} may be visited no more than {n}",
        "you can't visit {a} more than {n}", "visits to {a} are limited to {n}",
        "{v} {a} a maximum of {n}", "avoid visiting {a} more than {n}",
        "do not go to {a} more often than {n}",
        "you are allowed to visit {a} at most {n}", "limit your visits to {a} to {n}",
        "{a} can't be visited more than {n}", "you must not visit {a} more than {n}",
        "{v} {a} up to {n} but not more", "{v} {a} at most {n}, or not at all",
        "it is fine to skip {a}, but never visit it more than {n}",
        "{a} may be visited {n} at the most",
        "{v} {a}, but no more than {n}", "{a} is not to be visited more than {n}",
        "make sure {a} is visited at most {n}", "{a} should be visited {n} at most",
        "{a} can be visited, but only up to {n}",
        "once you have visited {a} {n}, do not go there again",
        "you may go to {a}, but not more than {n} in total",
        "{v} {a} no more than {n}", "{v} {a} {n} or fewer", "{v} {a} {n} or less",
        "{a} should not be visited more than {n}", "keep your visits to {a} to {n} or fewer",
        "{a} may be visited, but not more than {n}", "{v} {a} not more than {n}",
        "only {v} {a} up to {n}", "visit {a} {n} at most, if at all",
    ),
    "exact_restricted_avoidance": (
        "{v} {a} exactly {n}", "go to {a} precisely {n}",
        "{v} {a} {n}, no more and no less", "{a} must be visited exactly {n}",
        "{v} {a} {n} and only {n}", "{v} {a} exactly {n}, not more, not less",
        "you have to visit {a} exactly {n}", "{a} should be visited precisely {n}",
        "{v} {a} {n} in total, no more, no fewer",
        "{v} {a} only {n}", "{v} {a} {n} exactly", "{a} is to be visited precisely {n}",
        "{v} {a} {n}, not one time more or less", "{v} {a} {n} - no more, no less",
        "{v} {a} exactly {n} in all", "you must {v} {a} {n}, neither more nor fewer",
        "{v} {a} {n}, but not more than that", "{v} {a} {n} and then never again",
        "{a} must be visited {n}, never more, never less",
        "{a} has to be visited {n}, no more, no less", "{v} {a} {n}, and not once more",
        "{v} {a} {n} in total", "{v} {a} {n} and never more than that",
        "{a} must be visited {n} and not again after that",
        "{v} {a} {n}, not fewer and not more", "you must visit {a} {n}, exactly",
    ),
    "past_avoidance": (
        "avoid {a} until you reach {b}", "do not go to {a} until you have visited {b}",
        "don't visit {a} before {b}", "stay away from {a} until {b} has been visited",
        "{a} is off limits until you reach {b}", "first go to {b}; until then, avoid {a}",
        "keep out of {a} till you have made it to {b}", "never enter {a} before visiting {b}",
        "{a} must be avoided until {b} is reached", "do not go near {a} until {b}",
        "go to {b}, and don't go to {a} before that",
        "you can only go to {a} once you have visited {b}; you must visit {b}",
        "until you have been to {b}, stay away from {a}",
        "you may not enter {a} before reaching {b}",
        "don't enter {a} until you've been to {b}", "{a} is forbidden until you have been to {b}",
        "only once you have visited {b} may you go to {a}; do visit {b}",
        "don't {v} {a} until you have been to {b}", "do not {v} {a} before {b} has been visited",
        "you must not {v} {a} until {b} is reached", "never {v} {a} until after {b}",
        "until {b} is behind you, do not {v} {a}",
        "{b} first, and only then may you go to {a} if you want",
        "make sure you have visited {b} before you ever {v} {a}",
        "put off going to {a} until you reach {b}", "not a single visit to {a} before {b}",
        "whether or not you {v} {a}, don't do it before {b}, and do reach {b}",
        "wait until you have been to {b} before you {v} {a}",
    ),
    "future_avoidance": (
        "after visiting {a}, never visit {b}", "once you have been to {a}, avoid {b}",
        "after {a}, stay away from {b}", "if you visit {a}, do not go to {b} afterwards",
        "{b} must be avoided after {a} is visited", "never go to {b} after going to {a}",
        "once {a} is reached, {b} is off limits",
        "after you reach {a} you must not go to {b} anymore",
        "whenever you visit {a}, never go to {b} after that",
        "do not go to {b} once you have visited {a}",
        "as soon as you have visited {a}, {b} is forbidden from then on",
        "after reaching {a}, avoid {b} for the rest of the flight",
    ),
    "delayed_reaction": (
        "whenever you visit {a}, go to {b} afterwards",
        "every time you go to {a}, visit {b} later",
        "each visit to {a} must be followed by a visit to {b}",
        "if you go to {a}, you must eventually go to {b}",
        "after each visit to {a}, eventually visit {b}",
        "any time {a} is visited, {b} must be visited at some point after",
        "visiting {a} requires visiting {b} later on",
        "whenever {a} is visited, {b} has to be visited eventually",
        "every time you reach {a}, make sure you reach {b} at some later time",
        "if you ever visit {a}, visit {b} sometime after",
        "each time you are at {a}, go to {b} eventually",
        "each time you visit {a}, visit {b} at some point afterwards",
        "whenever you reach {a}, you must reach {b} later",
        "if you ever go to {a}, {b} must follow at some point",
        "each visit to {a} must be followed, sooner or later, by a visit to {b}",
        "every visit to {a} should eventually lead on to {b}",
        "after every trip to {a}, go to {b} at some later time",
        "{v} {b} sometime after each visit to {a}",
        "each time you find yourself at {a}, you need to reach {b} eventually",
        "whenever you pass {a}, head to {b} afterwards",
        "each time you fly past {a}, {v} {b} later on",
        "any time you end up at {a}, {b} should follow sometime after",
        "every visit to {a} calls for a visit to {b} at some later point",
    ),
    "prompt_reaction": (
        "whenever you visit {a}, go to {b} immediately after",
        "every time you reach {a}, go straight to {b} next",
        "after each visit to {a}, your next stop must be {b}",
        "if you go to {a}, go directly to {b} right after",
        "{b} must always come immediately after {a}",
        "visit {b} right after every visit to {a}",
        "each time you are at {a}, the very next place must be {b}",
        "whenever {a} is visited, {b} must be visited right after it",
        "every visit to {a} is immediately followed by a visit to {b}",
        "as soon as you visit {a}, go to {b} next",
        "whenever you pass {a}, head straight to {b}",
        "each time you fly past {a}, {v} {b} right away",
        "after any stop at {a}, {b} must be the very next stop",
        "every time you leave {a}, the next place you go is {b}",
    ),
    "bound_delay": (
        "visit {b} right after {a}, and only right after {a}",
        "go to {b} immediately after {a} and at no other time",
        "whenever you visit {a} go to {b} next, and visit {b} only right after {a}",
        "{b} must come right after {a}, and {b} may only come right after {a}",
        "every visit to {a} leads straight to {b}, and every visit to {b} comes straight after {a}",
        "visit {a} if and only if you visit {b} next",
        "you are at {b} exactly when you were at {a} just before",
        "go to {b} next exactly when you are at {a}, never otherwise",
        "{b} comes right after {a} every time, and never without {a} right before it",
        "go to {b} right after every visit to {a}, and never go to {b} otherwise",
        "{b} must follow {a} immediately, and {b} may only happen right after {a}",
        "whenever you are at {a}, be at {b} next, and be at {b} only if you were at {a} "
        "just before",
        "each time you leave {a}, go directly to {b}; never go to {b} in any other case",
        "visiting {a} means going to {b} next, and going to {b} means you were just at {a}",
        "{v} {b} immediately after {a} and only then",
        "the step after {a} is always {b}, and {b} happens only right after {a}",
    ),
    "wait": (
        "stay at {a} until you go to {b}", "wait at {a} until {b}",
        "remain at {a} until reaching {b}", "don't leave {a} until you go on to {b}",
        "keep at {a} until {b}", "hover at {a} until you can go to {b}",
        "remain in {a} till {b}", "stay in {a} and then go to {b}, not leaving {a} before",
        "be at {a} the whole time until {b}", "stay at {a} up until {b}",
        "wait in {a} until it is time to go to {b}",
        "don't move away from {a} until you go to {b}",
        "hold position at {a} until you head to {b}", "linger at {a} until you move on to {b}",
    ),
}
"""The phrasings of each family; a family with a "2" twin has phrasings that need exactly two
landmarks (the twin is used for pairs besides the list phrasings), "visit1" is visit of one."""

REORDERED: dict[str, tuple[str, ...]] = {
    "sequenced_visit": (
        "{v} {B}", "{v} {z} last, and before it {H}", "save {z} for last; before it, {v} {H}",
        "{v} {z} after {H}", "{v} {T}, but start with {a}", "{v} {T}, but begin at {a}",
        "{v} {T}, but {v} {a} before all of them", "{v} {T}; before any of them, {v} {a}",
        "{v} {I}, and stop at {m} between {p} and {q}",
        "{v} {I}, with a stop at {m} on the way from {p} to {q}", "{v} {P}",
        "{v} {I}, and somewhere between {p} and {q}, {v} {m}",
    ),
    "ordered_visit": (
        "{Q}; {v} each of them", "{Q}, and make sure every one of them is visited",
        "do not {v} {K}, and {v} all of them", "never {v} {K}; each of them must be visited",
        "{v} {z} last, and before it {H}, none of them before its turn",
        "{v} {z}, but only after {H}, and none of those out of turn",
        "{v} {T} in that order, but start with {a}, and go to none of them before its turn",
        "{v} {T}, none before its turn, and not one of them before {a}",
        "{v} {I} in that order, and {m} between {p} and {q}, with no place visited before "
        "its turn",
        "{v} {B}, and none of them before its turn",
        "{v} all of them, but {Q}", "visiting {K} is not allowed, and each must be visited",
    ),
    "strictly_ordered_visit": (
        "{v} {z} last and before it {H}, each only once before moving on to the next",
        "{v} {T} in that order, but start with {a}; visit each only once before the next",
        "{v} {B}, visiting each only once before going on to the next",
        "{v} {I} in strict order, and {m} between {p} and {q}, each one time only before "
        "the next",
        "{Q}; {v} each of them, and never go back to one before reaching the next",
        "do not {v} {K}, {v} all of them, and do not return to one before reaching the next",
        "{v} {T}, each once and in that order, but begin at {a}, just once, before all of them",
        "{v} {z}, but only after {H}, each of those once, without going back before the next",
    ),
}
"""Phrasings of lists of three or more that name the stops in another order than they are
flown (the module docstring says how); besides the family's others, lists of 3+ only."""

BACKWARD_STYLES: tuple[Callable[[Sequence[str]], str], ...] = (
    lambda xs: ", before that ".join(xs[::-1]),
    lambda xs: ", and before that ".join(xs[::-1]),
    lambda xs: ", preceded by ".join(xs[::-1]),
    lambda xs: " after ".join(xs[::-1]),
    lambda xs: ", which comes after ".join(xs[::-1]),
)
"""A sequence said back to front, the last stop first."""

ONLY_AFTER_STYLES: tuple[Callable[[Sequence[tuple[str, str]]], str], ...] = (
    lambda ps: ", and ".join(f"{b} only after {a}" for a, b in ps),
    lambda ps: "; ".join(f"{b} not before {a}" for a, b in ps),
    lambda ps: f"{ps[0][1]} may only be visited after {ps[0][0]}"
    + "".join(f", and {b} only after {a}" for a, b in ps[1:]),
    lambda ps: f"{ps[0][1]} must not be visited before {ps[0][0]}"
    + "".join(f", nor {b} before {a}" for a, b in ps[1:]),
    lambda ps: ", and ".join(f"{b} not until {a} has been visited" for a, b in ps),
)
"""An order said as a chain from the last pair back ({Q}), over (earlier, later) pairs given
last pair first: "C only after B, and B only after A"."""

BARE: dict[str, tuple[str, ...]] = {
    "sequenced_visit": ("{C}", "{S}", "{L}", "{C}, one after another", "{L}, in the order I said"),
    "sequenced_visit2": ("{a}, then {b}", "{a} and then {b}", "{a}, {b}", "{a} and {b}",
                         "{a} first, then {b}", "{a}, and after that {b}"),
}
"""A route said as a bare list of its stops, with no verb (the module docstring says why it is a
route). By default these are among their family's other phrasings (about one in four or five);
`render`'s bare_share says them with a share of their own (`ltl-annotate --bare-share`)."""

AVOID_AFTER: dict[str, tuple[str, ...]] = {
    "but": (", but never fly over {x}", " but never fly over {x}", ", but avoid {x}",
            " but avoid {x}", ", but stay away from {x}", " but don't go near {x}",
            ", but never go to {x}", ", but do not enter {x}", ", but keep away from {x}",
            " but never pass over {x}", ", but {x} is off limits", ", but {x} must be avoided",
            ", but not through {x}", ", but never over {x}", ", but don't fly over {x}",
            ", but you can't go to {x}", " but never enter {x}", ", but never visit {x}",
            " but keep clear of {x} the whole time", ", but whatever you do, avoid {x}"),
    "while": (" while avoiding {x}", ", while avoiding {x}", " while staying away from {x}",
              " while keeping your distance from {x}", " while never flying over {x}",
              ", all the while avoiding {x}", " while keeping out of {x}",
              " while you stay away from {x}", " while not going near {x}"),
    "without": (" without flying over {x}", ", without going past {x}",
                " without going through {x}", " without ever entering {x}",
                " without visiting {x}", " without going near {x}", " without crossing {x}",
                " without passing over {x}", ", without going to {x}"),
    "and": (", and avoid {x}", " and never fly over {x}", " and stay away from {x}",
            ", and don't go to {x}", ", and never go near {x}", ", and keep out of {x}",
            " and avoid {x} at all times", ", and {x} must be avoided", " and do not visit {x}"),
    "participle": (", avoiding {x}", ", never flying over {x}", ", avoiding {x} at all times",
                   ", staying clear of {x}", ", keeping away from {x}", ", never over {x}"),
    "sentence": (". avoid {x}", ". never fly over {x}", ". do not go near {x}",
                 ". stay away from {x} at all times", ". {x} is off limits",
                 ". {x} must be avoided", ". don't enter {x}", ". keep clear of {x}",
                 ". you may not fly over {x}", "; avoid {x}", "; never go to {x}",
                 ". under no circumstances go to {x}", ". and never fly over {x}",
                 ", though never over {x}", ", just don't go near {x}"),
}
"""An avoid clause said after a task, by how English attaches it: "but", "while", "without",
", and", a participle, or a sentence of its own. {x}: the landmarks kept away from."""

AVOID_BEFORE = ("avoid {x}.", "never fly over {x}.", "without going through {x},",
                "staying away from {x},", "{x} is off limits.", "do not enter {x}.",
                "without ever flying over {x},", "while avoiding {x},", "avoiding {x},",
                "never going near {x},", "keep away from {x} and", "don't fly over {x}, and",
                "{x} must be avoided.", "never go to {x}, but")
"""An avoid clause said before the task it constrains."""

AVOID_UNTIL_AFTER = (", but don't enter {x} until you have been to {a}",
                     ", but avoid {x} until you reach {a}",
                     " but stay away from {x} until {a} has been visited",
                     ", and don't go to {x} before {a}",
                     " while staying out of {x} until you make it to {a}",
                     ", but never fly over {x} before reaching {a}",
                     " without entering {x} before {a}",
                     ". do not go near {x} until you have visited {a}",
                     ", and keep out of {x} till you reach {a}",
                     ", but not over {x} before {a}")
"""A clause keeping away from {x} only until the task's landmark {a} is reached."""


def avoid_after(rng: random.Random) -> str:
    """An avoid clause to append, each way of attaching it equally likely."""
    return rng.choice(AVOID_AFTER[rng.choice(sorted(AVOID_AFTER))])


SEQUENCE_STYLES: tuple[Callable[[Sequence[str], random.Random], str], ...] = (
    lambda xs, r: ", then ".join(xs),
    lambda xs, r: " and then ".join(xs),
    lambda xs, r: ", ".join(xs[:-1]) + ", and then " + xs[-1] if len(xs) > 1 else xs[0],
    lambda xs, r: ", after that ".join(xs),
    lambda xs, r: ", then on to ".join(xs),
    lambda xs, r: (f"first {xs[0]}, " + "".join(f"then {x}, " for x in xs[1:-1])
                   + f"and finally {xs[-1]}") if len(xs) > 1 else xs[0],
    lambda xs, r: ". then ".join(xs),
    lambda xs, r: "; next stop ".join(xs),
    lambda xs, r: ", ".join(xs[:-1]) + " and lastly " + xs[-1] if len(xs) > 1 else xs[0],
    lambda xs, r: " then ".join(xs),
    lambda xs, r: ", ".join(xs) + ", in that order" if len(xs) > 1 else xs[0],
    lambda xs, r: ", and once there, ".join(xs),
)


INNER_SEQUENCE_STYLES = tuple(SEQUENCE_STYLES[i] for i in (0, 1, 2, 3, 4, 9))
"""The sequence styles that fit inside a longer phrase: without "first ... and finally",
"lastly" or a full stop, which would contradict the stop said first or last around them, nor
"in that order", which the phrase says itself."""


def list_phrase(xs: Sequence[str], joiner: str, rng: random.Random) -> str:
    """ "A", "A and B", "A, B and C" / "A, B, and C" / "A and B and C"."""
    if len(xs) == 1:
        return xs[0]
    style = rng.randrange(3)
    if style == 0:
        return ", ".join(xs[:-1]) + f" {joiner} " + xs[-1]
    if style == 1 and len(xs) > 2:
        return ", ".join(xs[:-1]) + f", {joiner} " + xs[-1]
    return f" {joiner} ".join(xs)


@dataclass(frozen=True)
class PatternIntent:
    """A family over landmark names (a count for restricted avoidance)."""

    family: str
    names: tuple[str, ...]
    count: int = 0


def templates_for(intent: PatternIntent, bare: bool = True) -> tuple[str, ...]:
    """The phrasings that fit the intent's family and number of landmarks (without the bare
    lists unless `bare`)."""
    family, k = intent.family, len(intent.names)

    def said(key: str) -> tuple[str, ...]:
        return TEMPLATES[key] + (BARE.get(key, ()) if bare else ())

    if family == "visit" and k == 1:
        return TEMPLATES["visit1"] + TEMPLATES["visit"][:4]
    if k == 2 and f"{family}2" in TEMPLATES:
        return said(f"{family}2") + said(family)
    if family == "choice" and k != 2:
        return tuple(t for t in TEMPLATES[family] if "{b}" not in t)
    return said(family) + (REORDERED.get(family, ()) if k >= 3 else ())


def bare_templates(intent: PatternIntent) -> tuple[str, ...]:
    """The intent's phrasings as a bare list of places (lists of two or more, sequences)."""
    if len(intent.names) < 2:
        return ()
    pair = BARE.get(f"{intent.family}2", ()) if len(intent.names) == 2 else ()
    return pair + BARE.get(intent.family, ())


def render(intent: PatternIntent, names: Sequence[str], rng: random.Random,
           bare_share: float | None = None) -> str:
    """One phrasing of the intent with the given (already spoken) names. With `bare_share`, an
    intent that has bare-list phrasings is said as one of them with that probability, and else
    by one of the others; without, the bare lists are among the others."""
    bare = bare_templates(intent) if bare_share is not None else ()
    template = rng.choice(bare if bare and rng.random() < bare_share
                          else templates_for(intent, bare=bare_share is None))
    slots = {"v": rng.choice(VISIT_VERBS),
             "L": list_phrase(names, "and", rng), "O": list_phrase(names, "or", rng),
             "S": rng.choice(SEQUENCE_STYLES)(list(names), rng), "C": ", ".join(names),
             "a": names[0], "b": names[1] if len(names) > 1 else names[0],
             "n": rng.choice(COUNT_WORDS.get(intent.count, ("once",)))}
    pairs = list(zip(names, names[1:]))
    if "{N}" in template:
        slots["N"] = list_phrase([f"{b} before {a}" for a, b in pairs], "or", rng)
    if "{R}" in template:
        slots["R"] = list_phrase([f"{a} again before {b}" for a, b in pairs], "or", rng)
    if any(template in said for said in REORDERED.values()):
        slots.update(reordered_slots(names, rng))
    return template.format(**slots)


def reordered_slots(names: Sequence[str], rng: random.Random) -> dict[str, str]:
    """The slots of `REORDERED` (module docstring) for a list of three or more."""
    pairs_back = list(zip(names, names[1:]))[::-1]
    i = rng.randrange(1, len(names) - 1)  # the stop put in between, never the first or last
    sequence = rng.choice(INNER_SEQUENCE_STYLES)
    return {"z": names[-1], "H": sequence(list(names[:-1]), rng),
            "T": sequence(list(names[1:]), rng), "B": rng.choice(BACKWARD_STYLES)(names),
            "I": sequence(list(names[:i]) + list(names[i + 1:]), rng), "m": names[i],
            "p": names[i - 1], "q": names[i + 1],
            "Q": rng.choice(ONLY_AFTER_STYLES)(pairs_back),
            "K": list_phrase([f"{b} before {a}" for a, b in pairs_back], "or", rng),
            "P": ", and ".join(f"{b} after {a}" for a, b in pairs_back)}
