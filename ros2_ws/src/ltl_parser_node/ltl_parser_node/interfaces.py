"""The parser's ROS interface: topic names, the /ltl/result JSON, and the instruction handling
that the node and the command line share (envelope, input checks, landmark mentions, parse).

An instruction is plain text or JSON ``{"id": "...", "text": "...", "dry_run": false}``
(``dry_run`` optional: true asks for the reading only, answered on /ltl/result and not sent on
/ltl/task to be flown, as ``bringup.py --confirm`` does). Every instruction gets one
result with its id: a parse, or an ``error`` saying what was wrong. Nothing here raises for bad
input; the checks turn into error results so a node never dies of what it was sent.
"""
from __future__ import annotations

import inspect
import itertools
import math
import re
import time
import unicodedata
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Protocol, Sequence

from ltl_parser_node.patterns import readback
from ltl_parser_node.semantics import equivalent, fly_alike, named_start
from ltl_parser_node.text import LandmarkMatcher, cased_words, osa_distance, words
from ltl_planner_node import ltl
from osm_map_server.interfaces import OPTIONAL_STR, check_keys
from osm_map_server.safe_json import PayloadError, read_json, write_json

if TYPE_CHECKING:
    from osm_map_server.environment import Environment

GENERAL_MODEL = "general"
"""models/general: the parser for every map without a model of its own."""

INSTRUCTION_TOPIC = "/instruction"
TASK_TOPIC = "/ltl/task"
RESULT_TOPIC = "/ltl/result"

MAX_INSTRUCTION_CHARS = 1000
MAX_MESSAGE_CHARS = 64 * MAX_INSTRUCTION_CHARS
"""Longest /instruction message read as JSON (the text inside is held to MAX_INSTRUCTION_CHARS)."""
MAX_ID_CHARS = 200
DEFAULT_BEAM = 20

_OPTIONAL_NUMBER = (float, int, type(None))
RESULT_KEYS: dict[str, type | tuple[type, ...]] = {
    "id": str, "instruction": str, "postfix": OPTIONAL_STR, "infix": OPTIONAL_STR,
    "score": _OPTIONAL_NUMBER, "nbest": list, "landmarks": list, "readback": OPTIONAL_STR,
    "ambiguous": bool, "alternatives": list, "dry_run": bool, "error": OPTIONAL_STR,
}
"""Keys of /ltl/result: a parse has error None; an error result has postfix, infix, score and
readback None, ambiguous false and empty nbest, landmarks and alternatives.

- ``postfix``, ``infix``, ``readback``, ``landmarks``: the best reading, in the shortest spelling
  of its meaning among the n-best (`distinct_readings`); ``score`` is the best candidate's;
- ``nbest``: candidates ({"postfix", "score"}: log-probability), best first, one per spelling
  that `ltl.simplify` tells apart;
- ``alternatives``: the other readings, each a different mission from the best and from each
  other (`semantics.fly_alike`: not LTLf-equivalent, `semantics.equivalent`, or on a map whose
  states hold at most one proposition, `Environment.exclusive_propositions`, not on-map
  equivalent; and not flown alike: "go to X" and "end at X" are one mission, the flight stops
  at X either way), at most MAX_ALTERNATIVES, best first, each
  {"postfix", "infix", "score", "readback"};
- ``ambiguous``: a reading that would fly otherwise than the best from the start they name
  ("from A go to B" read `a & F b` and `F (a & F b)` fly alike from A; `rival_gap`) has a
  log-probability within AMBIGUITY_MARGIN of the best's: the instruction should be confirmed
  or rephrased;
- ``dry_run``: the instruction asked for its reading only; no task follows on /ltl/task."""
CANDIDATE_KEYS: dict[str, type | tuple[type, ...]] = {"postfix": str, "score": (float, int)}
ALTERNATIVE_KEYS: dict[str, type | tuple[type, ...]] = {"postfix": str, "infix": str,
                                                        "score": (float, int), "readback": str}
MAX_ALTERNATIVES = 3
AMBIGUITY_MARGIN = 0.5
"""Nats: a rival reading at least e^-0.5 (61%) as likely as the best makes a parse ambiguous.
Chosen on dev data only (set A's dev split and a fresh annotator sample, `ltl-annotate
--patterns 1500 --seed 83`), as the margin with the best F1 of the flag for wrong top parses,
averaged over the two (models/helsinki/README.md, "Ambiguity"); 1.0 before."""
READING_TIMEOUT_S, READINGS_BUDGET_S = 1.0, 2.0
"""Seconds MONA may take on one pair of readings, and on all of one parse's pairs together
(`distinct_readings`): a formula MONA is slow on must not hold up the parser node."""


class InstructionError(ValueError):
    """An instruction that cannot be parsed; the message says why, for the error result."""


class Parser(Protocol):
    """What the service needs of a parser: ``SemanticParser`` and the baseline both fit."""

    def parse(self, text: str) -> Sequence:
        """Candidates (with ``postfix`` and ``score``), best first; may take ``beam=``."""


def model_dir_for(environment: str, models_dir: Path | None = None) -> Path:
    """The model an environment is parsed with: <models>/<environment> when it holds one, else
    the general parser, <models>/general, which grounds any map's landmarks by name. <models>
    is models_dir, else the folder `locations.models_dir` finds (FolderNotFound if none)."""
    from ltl_parser_node.locations import models_dir as find_models
    root = Path(models_dir) if models_dir is not None else find_models()
    own = root / environment
    return own if (own / "config.json").is_file() else root / GENERAL_MODEL


# --------------------------------------------------------------------------- the result JSON

@dataclass(frozen=True)
class Meaning:
    """One meaning among a parse's candidates: the shortest spelling of it that they hold, and
    the log-probability of the likeliest candidate that means it."""

    postfix: str
    score: float


def distinct_readings(candidates: Sequence, limit: int = 1 + MAX_ALTERNATIVES,
                      exclusive: bool = False) -> list[Meaning]:
    """The candidates' meanings, best first, at most ``limit``: a candidate that flies like a
    better one (`semantics.fly_alike`: equivalent, or the same mission, as `F x` and `F G x`)
    adds no reading, but its spelling is shown when shorter and strictly equivalent
    ("F (a & F (a & F b))" reads back as "F (a & F b)"), so the best reading says what the
    model read. With ``exclusive`` (a map whose states hold at most one proposition) readings
    are compared on the map (`semantics.equivalent(..., exclusive=True)`). Only the first
    2 * limit candidates are compared. MONA gets READING_TIMEOUT_S per pair and is not asked
    once READINGS_BUDGET_S have passed: a pair not shown equivalent in time counts as two
    meanings (one alternative too many, never one lost)."""
    deadline = time.monotonic() + READINGS_BUDGET_S
    kept: list[Meaning] = []
    for c in candidates[:2 * limit]:
        timeout = READING_TIMEOUT_S if time.monotonic() < deadline else 0.0
        same = next((i for i, k in enumerate(kept)
                     if fly_alike(c.postfix, k.postfix, timeout, exclusive)), None)
        if same is None and len(kept) < limit:
            kept.append(Meaning(c.postfix, float(c.score)))
        elif same is not None and len(c.postfix.split()) < len(kept[same].postfix.split()) \
                and equivalent(c.postfix, kept[same].postfix, timeout):
            kept[same] = Meaning(c.postfix, kept[same].score)
    return kept


def rival_gap(readings: Sequence[Meaning], exclusive: bool = False) -> float:
    """How many nats the best reading leads the likeliest one that would fly otherwise from
    where they say the flight starts (`semantics.fly_alike` from their `named_start`; inf when
    none does): "from A go to B" read `a & F b` or `F (a & F b)` is one flight from A, and
    refused elsewhere by the first."""
    best = readings[0]
    for other in readings[1:]:
        start = named_start(best.postfix, other.postfix)
        if not fly_alike(best.postfix, other.postfix, READING_TIMEOUT_S, exclusive, start):
            return best.score - other.score
    return math.inf


def parse_result(instruction_id: str, instruction: str, candidates: Sequence,
                 names: Mapping[str, str], exclusive: bool = False) -> dict:
    """The result for a parse: the best reading's forms (the shortest spelling of the best
    candidate's meaning), read-back and grounded landmarks, the other readings that mean
    something else (on the map, with ``exclusive``: `distinct_readings`), and whether the best
    two are too close."""
    readings = distinct_readings(candidates, exclusive=exclusive)
    best = ltl.parse_postfix(readings[0].postfix)
    grounded = sorted(ltl.propositions(best))
    alternatives = [{"postfix": c.postfix, "infix": ltl.to_infix(ltl.parse_postfix(c.postfix)),
                     "score": float(c.score),
                     "readback": readback(ltl.parse_postfix(c.postfix), names)}
                    for c in readings[1:]]
    ambiguous = rival_gap(readings, exclusive) < AMBIGUITY_MARGIN
    return {
        "id": instruction_id, "instruction": instruction, "postfix": readings[0].postfix,
        "infix": ltl.to_infix(best), "score": float(candidates[0].score),
        "nbest": [{"postfix": c.postfix, "score": float(c.score)} for c in candidates],
        "landmarks": [names.get(p, p) for p in grounded],
        "readback": readback(best, names), "ambiguous": bool(ambiguous),
        "alternatives": alternatives, "dry_run": False, "error": None,
    }


def error_result(instruction_id: str, instruction: str, message: str) -> dict:
    """The result for an instruction that could not be parsed (its text echoed at most
    MAX_INSTRUCTION_CHARS long, so an oversized input is not sent back whole)."""
    return {"id": instruction_id, "instruction": instruction[:MAX_INSTRUCTION_CHARS],
            "postfix": None, "infix": None, "score": None, "nbest": [], "landmarks": [],
            "readback": None, "ambiguous": False, "alternatives": [], "dry_run": False,
            "error": message}


def result_to_json(result: dict) -> str:
    """Serialise a result after checking it, so that no malformed result is ever published."""
    return write_json(check_result(result))


def result_from_json(text: str) -> dict:
    """Read and check a /ltl/result message (raises ValueError with a clear message)."""
    return check_result(read_json(text, RESULT_TOPIC))


def check_result(payload: object) -> dict:
    """Check keys, types and the parse/error consistency of a result."""
    if not isinstance(payload, dict):
        raise ValueError(f"/ltl/result must be a JSON object, got {type(payload).__name__}")
    check_keys(payload, RESULT_KEYS, "/ltl/result")
    for i, candidate in enumerate(payload["nbest"]):
        if not isinstance(candidate, dict):
            raise ValueError(f"/ltl/result nbest[{i}] must be an object")
        check_keys(candidate, CANDIDATE_KEYS, f"/ltl/result nbest[{i}]")
    for i, alternative in enumerate(payload["alternatives"]):
        if not isinstance(alternative, dict):
            raise ValueError(f"/ltl/result alternatives[{i}] must be an object")
        check_keys(alternative, ALTERNATIVE_KEYS, f"/ltl/result alternatives[{i}]")
    if not all(isinstance(name, str) for name in payload["landmarks"]):
        raise ValueError("/ltl/result landmarks must be a list of names")
    if (payload["error"] is None) == (payload["postfix"] is None):
        raise ValueError("/ltl/result has exactly one of postfix and error")
    return payload


# --------------------------------------------------------------------------- instruction input

@dataclass(frozen=True)
class Instruction:
    """An instruction; a dry run is answered on /ltl/result but not sent to be flown."""

    id: str
    text: str
    dry_run: bool = False


_ENVELOPE_START = re.compile(r'\s*\{\s*"')
_ENVELOPE_ID = re.compile(r'"id"\s*:\s*("(?:[^"\\]|\\.){0,%d}"|-?\d{1,%d})\s*[,}]'
                          % (MAX_ID_CHARS, MAX_ID_CHARS))


def read_instruction(raw: str, default_id: str) -> Instruction:
    """Unpack plain text or ``{"id", "text"}`` JSON. An object without a string text, a bad
    id, or a text that starts like an object but cannot be read (too large, too deep, a
    number too long) is an InstructionError; anything else that is not a JSON object is plain
    text. The text itself is checked by ``check_text``."""
    try:
        payload = read_json(raw, INSTRUCTION_TOPIC, max_chars=MAX_MESSAGE_CHARS)
    except PayloadError as exc:
        if _ENVELOPE_START.match(raw):
            raise InstructionError(f"unreadable instruction JSON: {exc}") from None
        return Instruction(default_id, raw)
    if not isinstance(payload, dict):
        return Instruction(default_id, raw)  # a bare JSON string or number is text too
    instruction_id = _checked_id(payload.get("id", default_id))
    text = payload.get("text")
    if not isinstance(text, str):
        raise InstructionError('instruction JSON needs a string "text" (got keys '
                               f'{sorted(payload)[:20]})')
    dry_run = payload.get("dry_run", False)
    if not isinstance(dry_run, bool):
        raise InstructionError('instruction JSON "dry_run" must be true or false')
    return Instruction(instruction_id, text, dry_run)


def _checked_id(value: object) -> str:
    if not isinstance(value, (str, int)) or isinstance(value, bool):
        raise InstructionError('instruction JSON "id" must be a string')
    text = str(value)
    if len(text) > MAX_ID_CHARS:
        raise InstructionError(f'instruction JSON "id" is {len(text):,} characters long '
                               f"(at most {MAX_ID_CHARS})")
    return text


def envelope_id(raw: str, default_id: str) -> str:
    """The id a raw instruction asked for, even when the rest of it is unusable: from the
    object when it reads, else from a well-formed leading "id" member of the broken text."""
    try:
        payload = read_json(raw, INSTRUCTION_TOPIC, max_chars=MAX_MESSAGE_CHARS)
    except PayloadError:
        found = _ENVELOPE_ID.search(raw[:MAX_MESSAGE_CHARS]) if _ENVELOPE_START.match(raw) \
            else None
        if found is None:
            return default_id
        try:
            payload = {"id": read_json(found.group(1), INSTRUCTION_TOPIC)}
        except PayloadError:
            return default_id
    try:
        return _checked_id(payload["id"]) if isinstance(payload, dict) and "id" in payload \
            else default_id
    except InstructionError:
        return default_id


def check_text(text: str, max_chars: int = MAX_INSTRUCTION_CHARS) -> str:
    """The stripped text, or InstructionError: empty, too long, or holding control characters."""
    stripped = text.strip()
    if not stripped:
        raise InstructionError("empty instruction: say where to fly, e.g. 'go to <landmark>'")
    if len(text) > max_chars:
        raise InstructionError(f"instruction too long: {len(text)} characters "
                               f"(at most {max_chars})")
    bad = sorted({f"U+{ord(ch):04X}" for ch in stripped
                  if unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co", "Cn")})
    if bad:
        raise InstructionError(f"instruction contains control characters ({', '.join(bad)})")
    if "\ufffd" in stripped:  # what bytes or escapes that are not Unicode text were read as
        raise InstructionError("instruction contains malformed text (U+FFFD stands for bytes "
                               "or a \\u escape that are not Unicode text)")
    return stripped


# --------------------------------------------------------------------------- landmark mentions

def environment_landmarks(environment: Environment) -> dict[str, list[str]]:
    """{proposition: [name, alias, ...]} of an osm_map_server Environment."""
    return {lm.proposition: [lm.name, *lm.aliases] for lm in environment.landmarks}


def parser_landmarks(parser: Parser) -> dict[str, list[str]]:
    """{proposition: [name, ...]} a loaded parser knows: the seq2seq vocabulary's landmark
    names, or the baseline's landmark classes."""
    vocab = getattr(parser, "vocab", None)
    if vocab is not None:
        return {p: list(names) for p, names in vocab.landmarks.items()}
    return {lm["proposition"]: [lm["name"]] for lm in getattr(parser, "landmarks", ())}


def merge_landmarks(*tables: Mapping[str, Sequence[str]]) -> dict[str, list[str]]:
    """One {proposition: names} table, names de-duplicated, first table's names first."""
    merged: dict[str, list[str]] = {}
    for table in tables:
        for prop, names in table.items():
            merged.setdefault(prop, [])
            merged[prop] += [n for n in names if n not in merged[prop]]
    return merged


def canonical_mentions(text: str, matcher: LandmarkMatcher, names: Mapping[str, str]) -> str:
    """The instruction's words with every landmark mention replaced by the landmark's name, so
    that a parser that learnt only the names (not the local names, partial names or typos the
    environment's matcher reads) still grounds them. Parsers read lower-case words only, so
    nothing they use is lost."""
    ws = words(text)
    out: list[str] = []
    position = 0
    for mention in matcher.find(ws):
        out += ws[position:mention.start]
        out.append(names.get(mention.proposition, " ".join(ws[mention.start:mention.end])))
        position = mention.end
    return " ".join(out + ws[position:])


_PLACE_CUES = frozenset("""to at visit reach avoid over via through from past near towards toward
between and or then leave enter into onto by around""".split())
_SENTENCE_WORDS = frozenset("""i please then go fly drone robot okay ok now first next finally
after before and or never do dont avoid visit""".split())
_ARTICLES = frozenset({"the", "a", "an"})
"""Never the start of a name, capitalised or not: "go to The Lantern Carriers" names the
Lantern Carriers."""


def unknown_places(text: str, matcher: LandmarkMatcher) -> list[str]:
    """Capitalised names the instruction sends the drone to (after "to", "visit", "avoid",
    "via", ... and an optional article) that are no known landmark: "go to Kiasma" on a map
    without it. Lower-case words are never taken for names (they may be plain words)."""
    cased = cased_words(text)
    lower = [w.lower() for w in cased]
    taken = [False] * len(cased)
    for m in matcher.find(words(text)):
        taken[m.start:m.end] = [True] * (m.end - m.start)
    found, i = [], 1
    while i < len(cased):
        before = lower[i - 1] if lower[i - 1] not in _ARTICLES or i < 2 else lower[i - 2]
        if not taken[i] and cased[i][0].isupper() and before in _PLACE_CUES \
                and lower[i] not in _SENTENCE_WORDS | _ARTICLES:
            j = i
            while j < len(cased) and not taken[j] and cased[j][0].isupper():
                j += 1
            found.append(" ".join(cased[i:j]))
            i = j
        else:
            i += 1
    return found


def closest_landmarks(phrase: str, names: Mapping[str, Sequence[str]], k: int = 3) -> list[str]:
    """The k landmark names nearest a phrase: by the smallest typo distance, relative to
    length, between any of their names (or name words) and any run of up to three of the
    phrase's words."""
    ws = [w for w in words(phrase) if len(w) > 2 and w not in _SENTENCE_WORDS | _PLACE_CUES]
    queries = {"".join(ws[i:j]) for i in range(len(ws)) for j in range(i + 1, min(len(ws), i + 3)
                                                                          + 1)}
    def distance(variants: Sequence[str]) -> float:
        keys = {"".join(words(v)) for v in variants} | {w for v in variants for w in words(v)
                                                         if len(w) > 3}
        return min((osa_distance(q, key) / max(len(q), len(key)) for key in keys
                    for q in queries if key), default=1.0)
    ranked = sorted(names.items(), key=lambda item: (distance(item[1]), item[1][0]))
    return [variants[0] for _, variants in ranked[:k]]


def mentioned_landmarks(text: str, matcher: LandmarkMatcher) -> list[str]:
    """Propositions of the landmarks the text names (any case, articles, small typos, partial
    names), in order of first mention."""
    return list(dict.fromkeys(m.proposition for m in matcher.find(words(text))))


# --------------------------------------------------------------------------- the shared service

class InstructionService:
    """Raw instruction -> result dict, for the node and the CLI alike.

    Holds the parser, or the reason there is none (then every answer is that error), and the
    landmark names ({proposition: [name, alias, ...]}): the first name is used for read-back and
    grounding, all of them to check that an instruction mentions a known landmark at all and to
    hand the parser each mention under the name it was trained on. ``exclusive_propositions``:
    the map's states hold at most one proposition (`Environment.exclusive_propositions`), so
    readings are told apart on the traces its flights give (`distinct_readings`).
    """

    def __init__(self, parser: Parser | None, landmarks: Mapping[str, Sequence[str]], *,
                 beam: int = DEFAULT_BEAM, max_chars: int = MAX_INSTRUCTION_CHARS,
                 load_error: str | None = None, exclusive_propositions: bool = False):
        if parser is None and load_error is None:
            raise ValueError("an InstructionService needs a parser or the reason it has none")
        if not 1 <= max_chars <= MAX_INSTRUCTION_CHARS:
            raise ValueError(f"max_chars must be in 1..{MAX_INSTRUCTION_CHARS}, got {max_chars}")
        self.landmarks = {p: list(names) for p, names in landmarks.items() if names}
        self.names = {p: names[0] for p, names in self.landmarks.items()}
        self.matcher = LandmarkMatcher(landmarks)
        self.general = bool(getattr(parser, "is_general", False))
        self.parser = parser.with_landmarks(landmarks) if self.general else parser
        self.parser_names = {p: names[0] for p, names in
                             (parser_landmarks(parser) if parser is not None else {}).items()
                             if names}
        self.beam = beam
        self.max_chars = max_chars
        self.load_error = load_error
        self.exclusive_propositions = exclusive_propositions
        self._ids = itertools.count(1)
        takes_beam = parser is not None and "beam" in inspect.signature(parser.parse).parameters
        self._parse_options = {"beam": beam} if takes_beam else {}

    @classmethod
    def unavailable(cls, reason: str) -> "InstructionService":
        """A service that answers every instruction with ``reason`` (e.g. no environment)."""
        return cls(None, {}, load_error=reason)

    @classmethod
    def load(cls, model_dir: Path, environment: Environment | None = None, *,
             beam: int = DEFAULT_BEAM, max_chars: int = MAX_INSTRUCTION_CHARS
             ) -> InstructionService:
        """Load the model in ``model_dir``; a failure is kept as the error every answer gives.

        ``environment`` (an osm_map_server Environment) supplies landmark names and aliases
        besides those the model knows.
        """
        from ltl_parser_node.evaluate import load_any_parser
        try:
            parser = load_any_parser(Path(model_dir))
        except Exception as exc:  # whatever stops a model loading is reported, never fatal
            return cls.unavailable(f"model {model_dir} failed to load: {exc}")
        known = environment_landmarks(environment) if environment is not None else {}
        exclusive = environment is not None and environment.exclusive_propositions
        if getattr(parser, "is_general", False):
            if environment is None:
                return cls.unavailable(f"{model_dir} is a general parser: it needs an "
                                       "environment whose landmarks it grounds")
            return cls(parser, known, beam=beam, max_chars=max_chars,
                       exclusive_propositions=exclusive)
        own = parser_landmarks(parser)
        if environment is not None and not set(own) <= set(known):
            trained = getattr(parser, "info", {}).get("environment", "another map")
            return cls.unavailable(
                f"model {model_dir} was trained for {trained!r}, whose landmarks "
                f"{environment.name!r} lacks; use models/{GENERAL_MODEL} for this map")
        return cls(parser, merge_landmarks(known, own), beam=beam, max_chars=max_chars,
                   exclusive_propositions=exclusive)

    def next_id(self) -> str:
        """The id of the next instruction that brings none ("instr-<n>"; thread-safe)."""
        return f"instr-{next(self._ids)}"

    def refuse(self, raw: str, default_id: str, message: str) -> dict:
        """The error result for an instruction not parsed at all (busy, internal error),
        with the id and text it asked for when those can be read."""
        try:
            instruction = read_instruction(raw, default_id)
        except InstructionError:
            instruction = Instruction(envelope_id(raw, default_id), raw)
        return error_result(instruction.id, instruction.text, message)

    def answer(self, raw: str, default_id: str | None = None) -> dict:
        """One result for one raw instruction: a parse or an error, always with its id
        (`default_id`, else the next "instr-<n>", when the instruction names none)."""
        default_id = default_id or self.next_id()
        try:
            instruction = read_instruction(raw, default_id)
        except InstructionError as exc:
            return error_result(envelope_id(raw, default_id), raw, str(exc))
        try:
            result = self._parse(instruction)
        except InstructionError as exc:
            result = error_result(instruction.id, instruction.text, str(exc))
        return {**result, "dry_run": instruction.dry_run}

    def _parse(self, instruction: Instruction) -> dict:
        text = check_text(instruction.text, self.max_chars)
        if self.parser is None:
            raise InstructionError(self.load_error or "no model loaded")
        mentioned = mentioned_landmarks(text, self.matcher)
        unknown = unknown_places(text, self.matcher)
        if unknown or not mentioned:
            raise InstructionError(self._unknown_message(text, unknown))
        slots = getattr(getattr(self.parser, "vocab", None), "slots", 0)
        if self.general and len(mentioned) > slots:
            raise InstructionError(f"too many landmarks: {len(mentioned)} named, at most "
                                   f"{slots} in one instruction")
        words_in = text if self.general else canonical_mentions(text, self.matcher,
                                                                self.parser_names)
        try:
            candidates = self.parser.parse(words_in, **self._parse_options)
        except Exception as exc:  # a parser bug must cost one answer, not the node
            raise InstructionError(f"the parser failed on this instruction: {exc!r}") from exc
        if not candidates:
            raise InstructionError("the parser found no formula for this instruction")
        return parse_result(instruction.id, instruction.text, candidates, self.names,
                            self.exclusive_propositions)

    def _unknown_message(self, text: str, unknown: Sequence[str]) -> str:
        """Which name is unknown and the landmarks nearest it (or, with no name to go by, the
        landmarks nearest the whole instruction)."""
        if unknown:
            closest = ", ".join(closest_landmarks(unknown[0], self.landmarks))
            return (f"unknown landmark {unknown[0]!r}: no landmark of this map is called that "
                    f"(closest: {closest})")
        closest = ", ".join(closest_landmarks(text, self.landmarks))
        return (f"no known landmark mentioned (closest: {closest}; known landmarks: "
                f"{', '.join(sorted(self.names.values()))})")
