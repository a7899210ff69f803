"""Synthetic annotators: simulated trajectories described in varied English, in the paper's format.

The embedded ``helsinki`` environment has no human instructions, so this writes them the way the
paper's annotators did: each simulated trajectory gets an *intent* (where it starts, the
landmarks it visits in order, a landmark it keeps away from) and several utterances phrasing that
intent (orderings, before/after reversals, directions and filler, avoid clauses, names with or
without articles, English or local names, small typos and case changes).

Two disjoint template sets, ``A`` for training and ``B`` held out, measure how well a parser
generalises to phrasings it never saw. The output is what ``ltl-train`` and ``ltl-eval`` read:
landmarks.json, train.tsv and paths.json. No formula is written: the intent's formula is only used
here to make the alternative path (paths.json ``alt_path``) one the instruction excludes, as the
paper's annotators were asked to. That is the weak signal that teaches what the trajectory alone
cannot: a trajectory that avoids X satisfies the formula with or without "avoid X", and one that
starts at S satisfies it with or without "from S"; only an alternative through X, or from
elsewhere, tells them apart.
"""
from __future__ import annotations

import argparse
import json
import math
import random
import re
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

from ltl_planner_node import ltl
from ltl_parser_node import grammar, patterns
from ltl_parser_node.data import TSV_COLUMNS

if TYPE_CHECKING:
    from osm_map_server.environment import Environment

UTTERANCES_PER_TRAJECTORY = 3


@dataclass(frozen=True)
class TemplateSet:
    """The phrasings of one annotator population. Slots: {start}, {place}, {a}, {b}, {x},
    {dir} (a compass heading with its trailing space, or empty)."""

    name: str
    openers: tuple[str, ...]        # filler that opens the utterance
    starts: tuple[str, ...]         # the starting landmark, said first
    firsts: tuple[str, ...]         # the first move
    thens: tuple[str, ...]          # each later move, appended to the previous one
    reversals: tuple[str, ...]      # two visits said back to front: {b} after {a}
    avoids_before: tuple[str, ...]  # an avoid clause that opens the instruction
    avoids_after: tuple[str, ...]   # an avoid clause appended at the end
    closers: tuple[str, ...]        # filler and punctuation that close it
    heading: str                    # how a compass direction is said: "{d} "


TEMPLATES: dict[str, TemplateSet] = {
    "A": TemplateSet(
        name="A",
        openers=("", "", "Please", "Drone,", "Okay,"),
        starts=("From {start},", "Starting at {start},", "Take off from {start} and",
                "Leave {start} and", "Begin at {start},"),
        firsts=("go {dir}to {place}", "fly {dir}to {place}", "head {dir}to {place}",
                "make your way to {place}", "proceed {dir}to {place}"),
        thens=(", then go to {place}", " and then {place}", ", then fly {dir}to {place}",
               ", after that head to {place}", " and continue to {place}"),
        reversals=("visit {b} after {a}", "go to {b} after you have been to {a}",
                   "reach {b}, but only after {a}"),
        avoids_before=("Avoid {x}.", "Never fly over {x}.", "Keeping away from {x},"),
        avoids_after=(", and avoid {x}", " while avoiding {x}", ", never fly over {x}",
                      ". Do not go near {x}", " but stay away from {x}"),
        closers=(".", ".", " please.", " and land there.", ", thanks."),
        heading="{d} ",
    ),
    "B": TemplateSet(
        name="B",
        openers=("", "", "Hey drone,", "Alright,", "Now"),
        starts=("Departing {start},", "Once you are at {start},", "You start at {start};",
                "Lifting off at {start},"),
        firsts=("travel {dir}to {place}", "navigate to {place}", "move {dir}towards {place}",
                "get to {place}"),
        thens=("; next, {place}", ", followed by {place}", ", and afterwards travel to {place}",
               ", subsequently {place}"),
        reversals=("get to {b}, but visit {a} before that", "before heading to {b}, stop at {a}",
                   "end at {b} once {a} has been visited"),
        avoids_before=("Stay out of {x} at all times.", "Without ever touching {x},"),
        avoids_after=(", keeping clear of {x}", ", without passing {x}",
                      " and make sure you never enter {x}", ", steering clear of {x}"),
        closers=(" and stop.", " and hover there.", "!", "; that is all."),
        heading="{d}wards ",
    ),
}

_COMPASS = ("east", "northeast", "north", "northwest", "west", "southwest", "south", "southeast")
P_START, P_MIDDLE, P_AVOID, P_AVOID_FIRST, P_REVERSAL = 0.5, 0.5, 0.3, 0.4, 0.35
P_HEADING, P_ALIAS, P_ARTICLE, P_NAME_CASE, P_LOWER, P_TYPO = 0.35, 0.3, 0.35, 0.1, 0.1, 0.1
_NEAR_CANDIDATES = 3  # avoid one of the few landmarks nearest the trajectory


@dataclass(frozen=True)
class Intent:
    """What an instruction asks: start here, visit these in order (the last is the goal), and
    never enter one landmark."""

    start: str | None
    waypoints: tuple[str, ...]
    avoid: str | None = None

    def formula(self) -> ltl.Formula:
        """start & F(w1 & F(w2 & ... F goal)) & G !avoid, as in the paper's examples."""
        body: ltl.Formula = ("F", ltl.proposition(self.waypoints[-1]))
        for name in reversed(self.waypoints[:-1]):
            body = ("F", ("&", ltl.proposition(name), body))
        if self.start is not None:
            body = ("&", ltl.proposition(self.start), body)
        if self.avoid is not None:
            body = ("&", body, ("G", ("!", ltl.proposition(self.avoid))))
        return body

    def landmarks(self) -> tuple[str, ...]:
        """Every landmark the instruction names."""
        named = ((self.start,) if self.start else ()) + self.waypoints
        return named + ((self.avoid,) if self.avoid else ())


@dataclass(frozen=True)
class Annotation:
    """One trajectory (landmark names in visiting order), the alternative the instruction
    excludes (empty if none), the intent and its utterances."""

    path: tuple[str, ...]
    alt_path: tuple[str, ...]
    intent: Intent
    utterances: tuple[str, ...]


def trace(names: Sequence[str]) -> list[set[str]]:
    """The states of a landmark sequence: one proposition true at each."""
    return [{ltl.proposition(n)} for n in names]


# --------------------------------------------------------------------------- intents

def choose_intent(rng: random.Random, path: Sequence[str], alt: Sequence[str],
                  near: Sequence[str]) -> tuple[Intent, tuple[str, ...]]:
    """An intent the path satisfies, and an alternative path it excludes.

    The simulated alternative is kept when the words exclude it. Otherwise the alternative is
    what an annotator would have been shown to make one of their words necessary (see
    ``counterexample``). ``near`` are landmarks off the path, nearest first.
    """
    start = path[0] if rng.random() < P_START else None
    middle = tuple(n for n in path[1:-1] if rng.random() < P_MIDDLE)
    off_path = [n for n in alt if n not in path]
    avoid = None
    if rng.random() < P_AVOID and (off_path or near):
        avoid = rng.choice(off_path) if off_path else rng.choice(list(near[:_NEAR_CANDIDATES]))
    intent = Intent(start, middle + (path[-1],), avoid)
    if excludes(intent, alt) and (avoid is None or avoid in alt):
        return intent, tuple(alt)
    return intent, counterexample(rng, intent, path, near)


def counterexample(rng: random.Random, intent: Intent, path: Sequence[str],
                   near: Sequence[str]) -> tuple[str, ...]:
    """A landmark sequence that breaks something the intent asks: it passes the avoided
    landmark (always, when there is one: nothing else teaches "avoid"), or else, chosen at
    random, starts elsewhere or skips a named visit. Empty when the intent asks only to reach
    the goal (every path there fits: there is nothing to exclude)."""
    if intent.avoid is not None:
        return tuple(path[:-1]) + (intent.avoid, path[-1])
    options = []
    if intent.start is not None and near:
        options.append((near[0],) + tuple(path[1:]))
    options += [tuple(n for n in path if n != visit) for visit in intent.waypoints[:-1]]
    return rng.choice(options) if options else ()


def excludes(intent: Intent, alt: Sequence[str]) -> bool:
    """Whether the (non-empty) alternative path violates the intent's formula."""
    return bool(alt) and not ltl.accepts(intent.formula(), trace(alt))


# --------------------------------------------------------------------------- phrasing

class Phraser:
    """Renders intents with one template set; all randomness comes from the given rng."""

    def __init__(self, templates: TemplateSet, variants: dict[str, tuple[str, ...]],
                 positions: dict[str, tuple[float, float]]):
        self.t = templates
        self.variants = variants  # landmark name -> spoken_names(), the usual one first
        self.positions = positions

    def utterance(self, rng: random.Random, intent: Intent) -> str:
        t = self.t
        parts = [rng.choice(t.openers)]
        avoid_first = intent.avoid is not None and rng.random() < P_AVOID_FIRST
        if avoid_first:
            parts.append(rng.choice(t.avoids_before).format(x=self.name(rng, intent.avoid)))
        if intent.start is not None:
            parts.append(rng.choice(t.starts).format(start=self.name(rng, intent.start)))
        parts.append(self.moves(rng, intent))
        if intent.avoid is not None and not avoid_first:
            parts[-1] += rng.choice(t.avoids_after).format(x=self.name(rng, intent.avoid))
        parts[-1] += rng.choice(t.closers)
        text = sentence_case([p for p in parts if p])
        return text.lower() if rng.random() < P_LOWER else text

    def moves(self, rng: random.Random, intent: Intent) -> str:
        """The visits in order, or (for two) back to front with before/after."""
        stops = intent.waypoints
        previous = [intent.start] if intent.start else []
        if len(stops) == 2 and rng.random() < P_REVERSAL:
            return rng.choice(self.t.reversals).format(a=self.name(rng, stops[0]),
                                                       b=self.name(rng, stops[1]))
        text = ""
        for i, stop in enumerate(stops):
            template = rng.choice(self.t.firsts if i == 0 else self.t.thens)
            heading = self.heading(rng, (previous or [None])[-1], stop)
            text += template.format(place=self.name(rng, stop), dir=heading)
            previous.append(stop)
        return text

    def heading(self, rng: random.Random, origin: str | None, target: str) -> str:
        """A compass direction from origin to target (sometimes), said the template set's way."""
        if origin is None or rng.random() >= P_HEADING:
            return ""
        (e0, n0), (e1, n1) = self.positions[origin], self.positions[target]
        octant = round(math.atan2(n1 - n0, e1 - e0) / (math.pi / 4)) % 8
        return self.t.heading.format(d=_COMPASS[octant])

    def name(self, rng: random.Random, landmark: str) -> str:
        return say_name(rng, self.variants[landmark])


def say_name(rng: random.Random, variants: Sequence[str]) -> str:
    """A landmark as people write it: a usual or other name, article or not, case, typo."""
    usual, *others = variants
    said = rng.choice(others) if others and rng.random() < P_ALIAS else usual
    if rng.random() < P_TYPO:
        said = typo(rng, said)
    if rng.random() < P_NAME_CASE:
        said = said.lower()
    if said.lower().startswith("the "):
        return said[4:] if rng.random() < P_ARTICLE else said
    return "the " + said if rng.random() < P_ARTICLE else said


def spoken_names(name: str, aliases: Sequence[str]) -> tuple[str, ...]:
    """Ways to write a landmark, the usual one first: the name without a parenthetical or a
    trailing " - CODE", the whole name, the parenthetical itself, and each local name ('A / B'
    is two names)."""
    bare = re.sub(r"\s*\([^)]*\)", "", name).strip() or name
    bare = bare.split(" - ")[0].strip() or bare
    inner = re.findall(r"\(([^)]*)\)", name)
    parts = [part.strip() for alias in aliases for part in alias.split("/")]
    return tuple(dict.fromkeys(n for n in (bare, name, *inner, *parts) if n))


def sentence_case(parts: Sequence[str]) -> str:
    """Join clauses with spaces, each starting upper-case after a full stop (and at the very
    start), lower-case otherwise ('Please' + 'Take off ...' -> 'Please take off ...')."""
    text = ""
    for part in parts:
        opens_sentence = not text or text.rstrip()[-1] in ".!?"
        head = part[0].upper() if opens_sentence else part[0].lower()
        text = f"{text} {head}{part[1:]}" if text else head + part[1:]
    return text


def typo(rng: random.Random, name: str) -> str:
    """One small slip in one long word: two letters swapped, one dropped or one doubled."""
    words = name.split(" ")
    long_words = [i for i, w in enumerate(words) if len(w) >= 6 and w.isalpha()]
    if not long_words:
        return name
    i = rng.choice(long_words)
    w = words[i]
    k = rng.randrange(1, len(w) - 2)
    slip = rng.choice(("swap", "drop", "double"))
    if slip == "swap":
        w = w[:k] + w[k + 1] + w[k] + w[k + 2:]
    elif slip == "drop":
        w = w[:k] + w[k + 1:]
    else:
        w = w[:k] + w[k] + w[k:]
    words[i] = w
    return " ".join(words)


# --------------------------------------------------------------------------- annotating an env

def annotate(env: Environment, n: int, seed: int, templates: str,
             per_trajectory: int = UTTERANCES_PER_TRAJECTORY) -> list[Annotation]:
    """Describe ``n`` simulated trajectories of an Environment with one template set."""
    from osm_map_server.trajectories import simulate
    if templates not in TEMPLATES:
        raise ValueError(f"unknown template set {templates!r} (choose from {sorted(TEMPLATES)})")
    positions = {lm.name: env.frame.to_enu(lm.lat, lm.lon)[:2] for lm in env.landmarks}
    variants = {lm.name: spoken_names(lm.name, lm.aliases) for lm in env.landmarks}
    phraser = Phraser(TEMPLATES[templates], variants, positions)
    rng = random.Random(f"{seed}:{templates}")
    annotations = []
    for trajectory in simulate(env, n, seed):
        path = _collapse(trajectory.landmarks)
        alt = _collapse(trajectory.alt_landmarks)
        if len(path) < 2:
            continue
        near = _nearest_off_path(path, positions)
        intent, alt = choose_intent(rng, path, alt, near)
        utterances = tuple(phraser.utterance(rng, intent) for _ in range(per_trajectory))
        annotations.append(Annotation(path, alt, intent, utterances))
    return annotations


def _collapse(names: Sequence[str]) -> tuple[str, ...]:
    """Landmark names in order with consecutive repeats removed."""
    return tuple(n for i, n in enumerate(names) if i == 0 or names[i - 1] != n)


def _nearest_off_path(path: Sequence[str],
                      positions: dict[str, tuple[float, float]]) -> list[str]:
    """Landmarks not on the path, nearest to it first."""
    def distance(name: str) -> float:
        e, n = positions[name]
        return min(math.hypot(e - positions[p][0], n - positions[p][1]) for p in path)
    return sorted((name for name in positions if name not in path), key=distance)


def write_dataset(env: Environment, annotations: Sequence[Annotation], out: Path) -> None:
    """landmarks.json, train.tsv and paths.json in the paper's format (ids = landmark index)."""
    out.mkdir(parents=True, exist_ok=True)
    ids = {lm.name: i for i, lm in enumerate(env.landmarks)}
    landmarks = {
        "city": env.name, "map_name": env.name, "env": env.name,
        "landmarks": [{"id": i, "name": lm.name, "lat": lm.lat, "lon": lm.lon,
                       "aliases": list(lm.aliases)} for i, lm in enumerate(env.landmarks)],
    }
    (out / "landmarks.json").write_text(json.dumps(landmarks, indent=1, ensure_ascii=False) + "\n",
                                        encoding="utf-8")
    rows = ["\t".join(TSV_COLUMNS)]
    paths = {}
    for k, a in enumerate(annotations):
        key = f"path_{k}.png"
        path_ids = [ids[n] for n in a.path]
        paths[key] = {"start": path_ids[0], "end": path_ids[-1], "path": path_ids,
                      "alt_path": [ids[n] for n in a.alt_path]}  # [] = none excluded
        for utterance in a.utterances:
            rows.append("\t".join((env.name, utterance, "|".join(a.path),
                                   "|".join(map(str, path_ids)), key)))
    (out / "train.tsv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    (out / "paths.json").write_text(json.dumps(paths, indent=1) + "\n", encoding="utf-8")


# --------------------------------------------------------------------------- mission patterns

@dataclass(frozen=True)
class LandmarkMap:
    """The landmarks of one map as the general parser's training sees them: each
    proposition's spoken names, the usual one first."""

    name: str
    variants: dict[str, tuple[str, ...]]

    def table(self) -> dict[str, list[str]]:
        """{proposition: [name, alias, ...]}, what a LandmarkMatcher is built from."""
        return {p: list(v) for p, v in self.variants.items()}

    @classmethod
    def from_environment(cls, env: Environment) -> LandmarkMap:
        return cls(env.name, {lm.proposition: spoken_names(lm.name, lm.aliases)
                              for lm in env.landmarks})

    @classmethod
    def from_names(cls, name: str, names: Sequence[str]) -> "LandmarkMap":
        return cls(name, {ltl.proposition(n): spoken_names(n, ()) for n in names})


@dataclass(frozen=True)
class PatternExample:
    """One synthetic instruction: its words, the map it is on, its family, the intent's
    formula (postfix over the map's propositions) and the trajectories that satisfy it and
    that break it (proposition traces; lassos, `patterns.Lasso`, for a recurrence)."""

    utterance: str
    map_name: str
    family: str
    formula: str
    positive: tuple[tuple[frozenset[str], ...], ...]
    negative: tuple[tuple[frozenset[str], ...], ...]

    def to_json(self) -> dict:
        def states(t):
            return [sorted(state) for state in t]

        def as_lists(ts):
            return [{"prefix": states(t.prefix), "cycle": states(t.cycle)}
                    if isinstance(t, patterns.Lasso) else states(t) for t in ts]
        return {"utterance": self.utterance, "map": self.map_name, "family": self.family,
                "formula": self.formula, "positive": as_lists(self.positive),
                "negative": as_lists(self.negative)}

    @classmethod
    def from_json(cls, payload: dict) -> "PatternExample":
        def states(t):
            return tuple(frozenset(state) for state in t)

        def as_traces(ts):
            return tuple(patterns.Lasso(states(t["prefix"]), states(t["cycle"]))
                         if isinstance(t, dict) else states(t) for t in ts)
        return cls(str(payload["utterance"]), str(payload["map"]), str(payload["family"]),
                   str(payload["formula"]), as_traces(payload["positive"]),
                   as_traces(payload["negative"]))


PATTERNS_FILE, MAPS_FILE = "patterns.jsonl", "maps.json"


def write_patterns(maps: Sequence[LandmarkMap], examples: Sequence[PatternExample],
                   out: Path) -> None:
    """OUT/patterns.jsonl (one example a line) and OUT/maps.json (their maps' names)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / MAPS_FILE).write_text(json.dumps({m.name: m.variants for m in maps}, indent=1,
                                            ensure_ascii=False) + "\n", encoding="utf-8")
    (out / PATTERNS_FILE).write_text("".join(json.dumps(e.to_json(), ensure_ascii=False) + "\n"
                                             for e in examples), encoding="utf-8")


def read_patterns(directory: Path) -> tuple[dict[str, LandmarkMap], list[PatternExample]]:
    """What `write_patterns` wrote: the maps by name and the examples."""
    directory = Path(directory)
    try:
        maps = {name: LandmarkMap(name, {p: tuple(v) for p, v in variants.items()})
                for name, variants in json.loads((directory / MAPS_FILE).read_text(
                    encoding="utf-8")).items()}
        examples = [PatternExample.from_json(json.loads(line)) for line in
                    (directory / PATTERNS_FILE).read_text(encoding="utf-8").splitlines()
                    if line.strip()]
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"cannot read pattern examples from {directory}: {exc}") from exc
    return maps, examples


# Real places: every patterns folder holds them under these names with the same spoken names.
SHARED_MAPS = ("helsinki", "prc")


@dataclass(frozen=True)
class MixPart:
    """One `--mix DIR:N`: the first N examples of the patterns folder DIR."""

    folder: Path
    count: int


def mix_part(spec: str) -> MixPart:
    """DIR:N as `--mix` takes it (the last colon splits, so DIR may hold one); N a positive
    integer."""
    folder, colon, count = spec.rpartition(":")
    if not colon or not folder:
        raise argparse.ArgumentTypeError(f"{spec!r} is not DIR:N")
    if not count.isdecimal() or int(count) < 1:
        raise argparse.ArgumentTypeError(f"{spec!r}: N must be a positive integer")
    return MixPart(Path(folder), int(count))


def renamed_apart(tag: str, maps: dict[str, LandmarkMap], examples: Sequence[PatternExample]
                  ) -> tuple[list[LandmarkMap], list[PatternExample]]:
    """The maps and examples with each made-up map's name prefixed by TAG ("TAG-random-3").
    Every `--patterns` run draws its own made-up maps under the same names (random-0..), so two
    folders' random-3 are different places; renamed, each example stays on the map it was
    written for. The shared real places (SHARED_MAPS) keep their names."""
    rename = {name: name if name in SHARED_MAPS else f"{tag}-{name}" for name in maps}
    return ([LandmarkMap(rename[name], m.variants) for name, m in maps.items()],
            [replace(e, map_name=rename[e.map_name]) for e in examples])


def mix_patterns(parts: Sequence[MixPart], seed: int = 0
                 ) -> tuple[list[LandmarkMap], list[PatternExample]]:
    """The first N examples of each folder, its made-up maps renamed apart by the folder's name,
    shuffled with SEED so that the trainer's dev part (the first examples) holds every folder;
    replaying old data beside new keeps a fine-tune from forgetting it. A folder holding fewer
    than N, two folders of one name, or a real place named differently raise ValueError."""
    merged: dict[str, LandmarkMap] = {}
    mixed: list[PatternExample] = []
    tags: set[str] = set()
    for part in parts:
        tag = part.folder.resolve().name
        if tag in tags:
            raise ValueError(f"two folders named {tag!r}: their made-up maps would collide")
        tags.add(tag)
        maps, examples = read_patterns(part.folder)
        if len(examples) < part.count:
            raise ValueError(f"{part.folder} holds {len(examples)} examples, not {part.count}")
        renamed_maps, renamed = renamed_apart(tag, maps, examples[:part.count])
        for m in renamed_maps:
            if merged.setdefault(m.name, m) != m:
                raise ValueError(f"{part.folder} names {m.name}'s landmarks differently")
        mixed += renamed
    random.Random(seed).shuffle(mixed)
    return list(merged.values()), mixed


_ADJECTIVES = ("old", "new", "north", "south", "east", "west", "red", "blue", "green", "grand",
               "central", "main", "little", "upper", "lower", "royal", "white", "black",
               "golden", "silver", "river", "hill", "lake", "harbor", "oak", "maple", "pine")
_NOUNS = ("library", "tower", "bridge", "market", "church", "school", "station", "park",
          "garden", "museum", "cafe", "bakery", "hospital", "stadium", "pier", "fountain",
          "gate", "square", "hall", "warehouse", "factory", "lab", "dorm", "gym", "pharmacy",
          "bank", "hotel", "theater", "chapel", "plaza", "bookstore", "pub", "diner",
          "observatory", "clinic", "arena", "depot", "mill", "barn", "lighthouse", "college",
          "post office", "fire station", "city hall", "parking lot", "playground", "court",
          "cinema", "gallery", "restaurant", "grocery store", "laundromat", "monument")
_SYLLABLES = ("ka", "lo", "mar", "vin", "ber", "ton", "sel", "ri", "dan", "ha", "wel", "mo",
              "ly", "gar", "en", "tor", "bel", "fi", "na", "sto", "ker", "pa", "ru", "shi")


def random_map(rng: random.Random, index: int, size: int = 12) -> LandmarkMap:
    """A made-up map: names like "Old Mill", "Kalovin Library", "Danton's Cafe"."""
    names: dict[str, str] = {}
    while len(names) < size:
        noun = rng.choice(_NOUNS)
        word = "".join(rng.choice(_SYLLABLES) for _ in range(rng.randint(2, 3))).capitalize()
        name = rng.choice((f"{rng.choice(_ADJECTIVES).capitalize()} {noun.title()}",
                           f"{word} {noun.title()}", f"{word}'s {noun.title()}",
                           f"{word} {rng.choice(_NOUNS).title()} {noun.title()}", word,
                           f"{noun.title()} {rng.randint(1, 9)}"))
        names.setdefault(ltl.proposition(name), name)
    return LandmarkMap.from_names(f"random-{index}", list(names.values()))


LANG2LTL_FAMILIES = ("visit", "sequenced_visit", "ordered_visit", "strictly_ordered_visit",
                     "patrolling", "global_avoidance", "past_avoidance",
                     "upper_restricted_avoidance", "lower_restricted_avoidance",
                     "exact_restricted_avoidance", "future_avoidance", "delayed_reaction",
                     "bound_delay", "wait", "prompt_reaction")
"""The catalogue families people ask for most (Menghi et al.'s visits, patrolling, avoidance
and reactions)."""
FLIGHT_FAMILIES = ("flight", "choice", "end_at", "stay")
"""What a flight adds: a start, a route, landing and things to keep away from ("flight"), a
choice, ending at a place, staying within one."""
P_FLIGHT = 0.3
P_FOCUS = 0.5
"""With focus families given, the share of instructions drawn from them alone."""
P_CONSTRAINED, P_AVOID_UNTIL, P_AVOID_BEFORE_TASK = 0.5, 0.15, 0.2
CONSTRAINED_FAMILIES = tuple(f for f in LANG2LTL_FAMILIES if f != "global_avoidance") + (
    "choice", "end_at")
"""The task families an avoid clause is attached to (with P_CONSTRAINED), so that "but",
"while", "without" and ", and" are said with avoidance in every family, not mostly with order
("but first", "but not before")."""
AVOID_UNTIL_FAMILIES = ("visit", "sequenced_visit", "ordered_visit", "strictly_ordered_visit",
                        "end_at")
"""The families that also get "keep away from X until you reach A" (A one of the task's)."""
FLIGHT_STOPS = (1, 1, 1, 2, 3, 4)
"""How many stops a flight's route has, drawn from these. One stop is half of them: "go to X,
never over Y" is what people ask most, and with a uniform 1-4 a 4,000-instruction file held
five two-landmark instructions worded "go to <X> avoid <Y>" once "without flying over",
", avoiding" and ". never fly over" all read "avoid" (`text.canonical_avoid`), against three
past avoidances worded "until <X> avoid <Y>" (`!y U x`): session 14's from-scratch run read
"go to X without flying over Y" as `!y U x` (session 15)."""
_LIST_SIZES = {"visit": (1, 5), "patrolling": (1, 5), "global_avoidance": (1, 5),
               "sequenced_visit": (2, 5), "ordered_visit": (2, 5),
               "strictly_ordered_visit": (2, 5), "choice": (2, 4)}
_OPENERS = ("", "", "", "", "please", "drone,", "robot,", "okay,", "alright,", "hey drone,",
            "now,", "next task:", "mission:")
_CLOSERS = (".", "", ".", " please.", "!", ", thanks.", " thank you.", ".")
_STARTS = ("from {s},", "starting at {s},", "take off from {s} and", "leave {s} and",
           "begin at {s},", "starting from {s},", "you are at {s};", "setting out from {s},")
_LANDINGS = (", then land at {c}", " and finally land at {c}", ", and end at {c}",
             ", then finish at {c}", " before landing at {c}", ", ending at {c}")


_THENS = (", then ", " and then ", ", after that ", ", and from there ", ". then ")


def said_before(rng: random.Random, clauses: Sequence[str], task: str, names: Sequence[str],
                ends: tuple[str, ...] = (".", ";")) -> str:
    """A clause to say before the task. A task that opens with a landmark name (a bare list of
    stops, a passive) gets only one that ends as `ends` says (its sentence, by default): after
    "keep away from {x} and" or "without going through {x}," its names would read as more of
    the avoided places, after "leave {s} and" as more places left."""
    if task.startswith(tuple(names)):
        clauses = [c for c in clauses if c.endswith(ends)]
    return rng.choice(clauses)


def _avoiding_on_the_first_leg(rng: random.Random, names: Sequence[str], avoided: str,
                               land: bool) -> str:
    """A route with the avoidance said after its first stop: "go to A while avoiding X, then
    B, then land at C". The avoidance still holds for the whole flight."""
    first = grammar.render(grammar.PatternIntent("visit", (names[0],)), names[:1], rng)
    rest = [*names[1:-1], ("land at " if land else "") + names[-1]]
    then = rng.choice(_THENS)
    clause = rng.choice([c for style, cs in sorted(grammar.AVOID_AFTER.items())
                         if style != "sentence" for c in cs])
    return first + clause.format(x=avoided) + then + then.join(rest)


def _route_formula(props: Sequence[str], land: bool) -> ltl.Formula:
    return patterns.landing_route(props) if land else patterns.sequenced_visit(props)


class PatternAnnotator:
    """Writes synthetic instructions of every mission pattern over many maps' landmarks."""

    def __init__(self, maps: Sequence[LandmarkMap], seed: int, focus: Sequence[str] = (),
                 bare_share: float | None = None, focus_share: float = P_FOCUS,
                 pairs_only: bool = False):
        if not maps:
            raise ValueError("the pattern annotator needs at least one map")
        unknown = sorted(set(focus) - set(patterns.FAMILIES))
        if unknown:
            raise ValueError(f"unknown pattern families {unknown} (choose from "
                             f"{sorted(patterns.FAMILIES)})")
        self.maps = list(maps)
        self.focus = tuple(focus)
        self.bare_share = bare_share  # grammar.render's: how often a sequence is a bare list
        self.focus_share = focus_share
        self.pairs_only = pairs_only  # lists of two: the grammar says orders back to front
        self.rng = random.Random(f"patterns:{seed}")

    def examples(self, n: int) -> list[PatternExample]:
        out: list[PatternExample] = []
        while len(out) < n:
            example = self.example()
            if example is not None:
                out.append(example)
        return out

    def example(self) -> PatternExample | None:
        rng = self.rng
        lmap = rng.choice(self.maps)
        if self.focus and rng.random() < self.focus_share:
            family = rng.choice(self.focus)
        else:
            family = (rng.choice(FLIGHT_FAMILIES) if rng.random() < P_FLIGHT
                      else rng.choice(LANG2LTL_FAMILIES))
        if family == "flight":
            text, formula, order = self._flight(lmap)
            found = patterns.traces(rng, formula, order=order)
        else:
            text, formula, order, names = self._pattern(lmap, family)
            if family in CONSTRAINED_FAMILIES and rng.random() < P_CONSTRAINED:
                text, constraint = self._constrain(lmap, family, formula, text, names)
                found = patterns.constrained_traces(rng, formula, constraint, order=order)
                formula = ("&", formula, constraint)
            else:
                found = patterns.traces(rng, formula, order=order)
        if found is None:
            return None
        utterance = sentence_case([p for p in (rng.choice(_OPENERS), text) if p])
        utterance += rng.choice(_CLOSERS) if utterance[-1] not in ".!?" else ""
        if rng.random() < P_LOWER:
            utterance = utterance.lower()
        return PatternExample(utterance, lmap.name, family, ltl.to_postfix(formula),
                              found.positive, found.negative)

    def _pick(self, lmap: LandmarkMap, k: int) -> list[str]:
        return self.rng.sample(sorted(lmap.variants), min(k, len(lmap.variants)))

    def _say(self, lmap: LandmarkMap, props: Sequence[str]) -> list[str]:
        return [say_name(self.rng, lmap.variants[p]) for p in props]

    def _pattern(self, lmap: LandmarkMap, family: str
                 ) -> tuple[str, ltl.Formula, list[str], list[str]]:
        """A phrasing of the family over landmarks of the map, its formula, the landmarks in
        the order the family takes them and their names as said."""
        rng = self.rng
        build = patterns.FAMILIES[family]
        if build.takes == "count":
            props, count = self._pick(lmap, 1), rng.randint(1, patterns.MAX_COUNT)
            intent = grammar.PatternIntent(family, tuple(props), count)
            formula = build.build(props[0], count)
        else:
            two = build.takes == "pair" or (self.pairs_only and build.takes == "list")
            low, high = (2, 2) if two else _LIST_SIZES.get(family, (1, 1))
            props = self._pick(lmap, rng.randint(low, high))
            intent = grammar.PatternIntent(family, tuple(props))
            formula = build.build(*((props,) if build.takes == "list" else props))
        names = self._say(lmap, props)
        return grammar.render(intent, names, rng, self.bare_share), formula, props, names

    def _constrain(self, lmap: LandmarkMap, family: str, task: ltl.Formula, text: str,
                   names: Sequence[str]) -> tuple[str, ltl.Formula]:
        """The task's words with a clause keeping away from one or two other landmarks (the
        whole flight, or until one of the task's landmarks is reached), and that constraint."""
        rng = self.rng
        named = sorted(ltl.propositions(task))
        others = sorted(set(lmap.variants) - set(named))
        if family in AVOID_UNTIL_FAMILIES and rng.random() < P_AVOID_UNTIL:
            avoided, reached = rng.choice(others), rng.choice(named)
            said_x, said_a = self._say(lmap, [avoided, reached])
            clause = rng.choice(grammar.AVOID_UNTIL_AFTER).format(x=said_x, a=said_a)
            return text + clause, patterns.past_avoidance(avoided, reached)
        avoided = rng.sample(others, 1 if rng.random() < 0.8 else 2)
        said = grammar.list_phrase(self._say(lmap, avoided), rng.choice(("and", "or")), rng)
        if rng.random() < P_AVOID_BEFORE_TASK:
            text = sentence_case([said_before(rng, grammar.AVOID_BEFORE, text, names)
                                  .format(x=said), text])
        else:
            text += grammar.avoid_after(rng).format(x=said)
        return text, patterns.global_avoidance(avoided)

    def _flight(self, lmap: LandmarkMap) -> tuple[str, ltl.Formula, list[str]]:
        """From a start (sometimes) along a route (sometimes ending with a landing), keeping
        away from one or two landmarks (sometimes); and the start and route in order."""
        rng = self.rng
        n_route, n_avoid = rng.choice(FLIGHT_STOPS), (0, 1, 1, 2)[rng.randrange(4)]
        has_start = rng.random() < 0.4
        props = self._pick(lmap, n_route + n_avoid + has_start)
        start = props.pop() if has_start else None
        avoid, route = props[n_route:], props[:n_route]
        land = rng.random() < 0.3
        names = self._say(lmap, route)
        if land and len(route) > 1:
            head = grammar.render(grammar.PatternIntent("sequenced_visit" if len(route) > 2
                                                        else "visit", tuple(route[:-1])),
                                  names[:-1], rng, self.bare_share)
            text = head + rng.choice(_LANDINGS).format(c=names[-1])
        else:
            family = "end_at" if land else ("visit" if len(route) == 1 else "sequenced_visit")
            text = grammar.render(grammar.PatternIntent(family, tuple(route)), names, rng,
                                  self.bare_share)
        formula = _route_formula(route, land)
        parts = [text]
        if start is not None:
            # "from S, A, B" is fine: the start is where the route begins
            parts.insert(0, said_before(rng, _STARTS, text, names, ends=(",", ";"))
                         .format(s=say_name(rng, lmap.variants[start])))
            formula = ("&", start, formula)
        if avoid:
            said = grammar.list_phrase(self._say(lmap, avoid), rng.choice(("and", "or")), rng)
            where = rng.random()
            if where < 0.3:
                parts.insert(0, said_before(rng, grammar.AVOID_BEFORE, text, names)
                             .format(x=said))
            elif where < 0.55 and len(route) > 1:
                parts[-1] = _avoiding_on_the_first_leg(rng, names, said, land)
            else:
                parts[-1] += grammar.avoid_after(rng).format(x=said)
            formula = ("&", formula, patterns.global_avoidance(avoid))
        return sentence_case(parts), formula, ([start] if start else []) + route


def pattern_maps(random_maps: int = 40, seed: int = 0) -> list[LandmarkMap]:
    """The maps of the synthetic pattern instructions: Helsinki, the PRC campus (when its data
    is there) and made-up maps. The paper's ten cities are left out, so that a model trained
    without one of them (leave-one-city-out) has never seen its names anywhere."""
    from osm_map_server.environment import MapError, load_environment
    maps: list[LandmarkMap] = []
    for name in SHARED_MAPS:
        try:
            maps.append(LandmarkMap.from_environment(load_environment(name)))
        except MapError:
            continue  # prc's data may be absent; the made-up maps still give variety
    rng = random.Random(f"maps:{seed}")
    return maps + [random_map(rng, i) for i in range(random_maps)]


def main(argv: Sequence[str] | None = None) -> int:
    """ltl-annotate --env helsinki --n N --seed S --templates A|B --out DIR, or --patterns N,
    or --mix DIR:N [DIR:N ...]"""
    parser = _argument_parser()
    args = parser.parse_args(argv)
    if args.mix is not None:
        return _write_mix(args, parser)
    if args.patterns is not None:
        return _write_pattern_data(args, parser)
    return _write_city_data(args, parser)


def _argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ltl-annotate", description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="helsinki", help="environment (registry name or file)")
    parser.add_argument("--n", type=int, default=300, help="trajectories to simulate")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of simulation and phrasing (with --mix: of the shuffle)")
    parser.add_argument("--templates", choices=sorted(TEMPLATES), default="A",
                        help="template set: A for training, B held out")
    parser.add_argument("--per-trajectory", type=int, default=UTTERANCES_PER_TRAJECTORY,
                        help="utterances per trajectory")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--patterns", type=int, metavar="N",
                        help="instead: N mission-pattern instructions over many maps (the "
                             "general parser's synthetic data), to OUT/patterns.jsonl")
    parser.add_argument("--random-maps", type=int, default=40,
                        help="with --patterns: made-up maps besides Helsinki and PRC")
    parser.add_argument("--focus", default="", metavar="FAMILIES",
                        help="with --patterns: comma-separated families that half of the "
                             "instructions are drawn from (the other half from all)")
    parser.add_argument("--bare-share", type=float, metavar="P",
                        help="with --patterns: say a sequence as a bare list of its places "
                             "(\"A, B, C\") with probability P (default: one of its phrasings)")
    parser.add_argument("--pairs", type=int, default=0, metavar="N",
                        help="with --patterns: then N more from --pair-families alone, each "
                             "over two landmarks (the grammar says orders back to front only "
                             "for pairs), drawn with seed S+1000; utterances already drawn are "
                             "dropped")
    parser.add_argument("--pair-families", default="", metavar="FAMILIES",
                        help="with --pairs: comma-separated families (repeat one to weight it)")
    parser.add_argument("--mix", type=mix_part, nargs="+", metavar="DIR:N",
                        help="instead: the first N pattern instructions of each patterns folder "
                             "DIR, each folder's made-up maps renamed apart (DIR's name as "
                             "prefix), shuffled, to OUT (to replay old data beside new)")
    return parser


def _write_mix(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """--mix: the pattern instructions of earlier folders, their maps renamed apart, to OUT."""
    if args.patterns is not None:
        parser.error("--mix and --patterns each make OUT's patterns; give one")
    try:
        maps, examples = mix_patterns(args.mix, args.seed)
    except ValueError as exc:
        parser.error(str(exc))
    return _save_patterns(maps, examples, args.out, f" from {len(args.mix)} folders")


def _write_pattern_data(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """--patterns: mission-pattern instructions over many maps, the general parser's data."""
    if args.patterns < 1 or args.pairs < 0:
        parser.error("--patterns must be at least 1 and --pairs not negative")
    if args.pairs and not args.pair_families:
        parser.error("--pairs needs --pair-families")
    if args.bare_share is not None and not 0.0 <= args.bare_share <= 1.0:
        parser.error("--bare-share must be a probability, from 0 to 1")
    maps = pattern_maps(args.random_maps, seed=args.seed)
    try:
        annotator = PatternAnnotator(maps, args.seed,
                                     [f for f in args.focus.split(",") if f],
                                     args.bare_share)
        pairs = PatternAnnotator(maps, args.seed + 1000,
                                 [f for f in args.pair_families.split(",") if f],
                                 args.bare_share, focus_share=1.0, pairs_only=True)
    except ValueError as exc:
        parser.error(str(exc))
    examples = annotator.examples(args.patterns)
    said = {e.utterance for e in examples}
    examples += [e for e in pairs.examples(args.pairs) if e.utterance not in said]
    return _save_patterns(maps, examples, args.out)


def _save_patterns(maps: Sequence[LandmarkMap], examples: Sequence[PatternExample], out: Path,
                   source: str = "") -> int:
    """Write OUT's patterns and maps and say so in one line (``source``: where they came from)."""
    write_patterns(maps, examples, out)
    print(f"ltl-annotate: {len(examples)} pattern instructions over {len(maps)} maps{source} -> "
          f"{out / PATTERNS_FILE}")
    return 0


def _write_city_data(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """The paper's format: one map's simulated trajectories, described by one template set."""
    if args.n < 1 or args.per_trajectory < 1:
        parser.error("--n and --per-trajectory must be at least 1")
    from osm_map_server.environment import MapError, load_environment
    try:
        env = load_environment(args.env)
    except MapError as exc:
        print(f"ltl-annotate: {exc}", file=sys.stderr)
        return 2
    annotations = annotate(env, args.n, args.seed, args.templates, args.per_trajectory)
    write_dataset(env, annotations, args.out)
    avoiding = sum(a.intent.avoid is not None for a in annotations)
    print(f"ltl-annotate: {len(annotations)} trajectories, "
          f"{sum(len(a.utterances) for a in annotations)} utterances ({avoiding} trajectories "
          f"with an avoid clause), template set {args.templates} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
