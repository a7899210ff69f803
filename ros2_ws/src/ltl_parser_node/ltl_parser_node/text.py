"""Instruction text: word tokenisation and robust landmark-name matching.

People write landmark names in any case, with or without articles, with typos ("Toscaninis",
"Edgerton Huose"), merged or split words ("Harvard Book Store" for "Harvard Bookstore") and
partial names ("the Jackson" for "Jackson Building"). The parser should not have to learn each
of those spellings from a few hundred examples, so the text is first normalised to lower-case
ASCII words and landmark mentions are found by fuzzy matching word n-grams against the names
(and aliases, and the distinctive parts of names). Each mention becomes one placeholder word
whose landmark the decoder can point at.

English has many ways to say "keep away from X" ("stay clear of", "without ever entering",
"bypassing", ...), and a few hundred training rows hold only some of them; words the training
rows never had reach the encoder as the unknown word. So the ordinary words of an instruction are
also normalised: every such phrase becomes the one word "avoid" (`AVOID_PHRASES`), which the
training rows do hold.

Fuzzy lookup uses a symmetric-deletion index (as in SymSpell): every key with up to ``d``
characters deleted is indexed, so a query only probes its own deletions, which keeps a parse
within a millisecond or so instead of comparing every n-gram with every name.
"""
from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations
from typing import Iterable, Mapping, Sequence

LANDMARK_TOKEN = "<lm>"
"""The placeholder word that stands for one landmark mention in the encoder's input."""

# Words that never identify a landmark on their own (function words, directions, verbs of
# motion): a name part made only of these is not a usable partial name.
_STOPWORDS = frozenset("""
a an the of & or to at in on by for from with into onto past near then go walk fly head turn
left right north south east west northeast northwest southeast southwest up down straight
st saint street avenue ave road rd building hall house square center centre park place
""".split())
_ARTICLES = frozenset(("the", "a", "an"))

_MIN_FUZZY_CHARS = 4
_MIN_PARTIAL_FUZZY_CHARS = 6


_ABBREVIATIONS = {"street": "st", "avenue": "ave", "road": "rd", "saint": "st",
                  "centre": "center", "theatre": "theater", "and": "&"}
"""Spellings that name the same thing, reduced to one form so "36th Street" reads "36th St"."""


def cased_words(text: str) -> list[str]:
    """The ASCII words of `words`, in their original case."""
    ascii_text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode()
    return re.findall(r"[A-Za-z0-9]+|&", re.sub(r"['\u2019`]", "", ascii_text))


def words(text: str) -> list[str]:
    """Lower-case ASCII words; apostrophes vanish ("Toscanini's" -> "toscaninis"), other
    punctuation separates ("Busch-Reisinger" -> "busch", "reisinger") except "&", which is the
    word "and"; common abbreviations are expanded to one form ("street" -> "st")."""
    return [_ABBREVIATIONS.get(w.lower(), w.lower()) for w in cased_words(text)]


_AVOID_VERBS = ("avoid", "avoids", "avoiding", "avoided", "bypass", "bypasses", "bypassing",
                "evade", "evades", "evading", "dodge", "dodging", "shun", "shunning",
                "circumvent", "circumventing", "skirt", "skirting")
_KEEP_AWAY = tuple(f"{verb} {away}" for verb in ("stay", "stays", "staying", "keep", "keeps",
                                                 "keeping", "steer", "steering", "remain")
                   for away in ("away from", "clear of", "out of", "off", "far from"))
_DONT = ("do not", "dont", "never", "please do not", "please dont", "without", "without ever",
         "not")
_ENTRY_VERBS = ("enter", "entering", "touch", "touching", "cross", "crossing", "visit",
                "visiting", "pass through", "passing through", "pass over", "passing over",
                "go through", "going through", "go over", "going over", "go near", "going near",
                "go into", "going into", "fly over", "flying over", "fly through",
                "flying through", "fly near", "flying near", "fly into", "flying into",
                "get near", "getting near", "approach", "approaching", "pass", "passing",
                "go to", "going to", "fly to", "flying to", "go by", "going by")
AVOID_PHRASES: frozenset[tuple[str, ...]] = frozenset(
    tuple(phrase.split()) for phrase in (*_AVOID_VERBS, *_KEEP_AWAY,
                                         *(f"{d} {e}" for d in _DONT for e in _ENTRY_VERBS)))
"""Word sequences that mean "keep away from what follows", each read as the word "avoid"."""
_LONGEST_AVOID = max(map(len, AVOID_PHRASES))


def replace_phrases(ws: Sequence[str], table: Mapping[tuple[str, ...], tuple[str, ...]],
                    longest: int) -> list[str]:
    """The words with every phrase of `table` (the longest match first, left to right)
    replaced by its words; `longest` is the table's longest phrase."""
    out: list[str] = []
    i = 0
    while i < len(ws):
        for n in range(min(longest, len(ws) - i), 0, -1):
            hit = table.get(tuple(ws[i:i + n]))
            if hit is not None:
                out.extend(hit)
                i += n
                break
        else:
            out.append(ws[i])
            i += 1
    return out


_AVOID_TABLE = dict.fromkeys(AVOID_PHRASES, ("avoid",))


def canonical_avoid(ws: Sequence[str]) -> list[str]:
    """The words with every `AVOID_PHRASES` phrase (longest first) replaced by "avoid"."""
    return replace_phrases(ws, _AVOID_TABLE, _LONGEST_AVOID)


_NUMBERS = {w: str(i) for i, w in enumerate(
    "zero one two three four five six seven eight nine ten eleven twelve".split())}
_ORDINAL_DIGITS = {f"{i}{suffix}": str(i) for i in range(1, 21) for suffix in ("st", "nd", "rd",
                                                                              "th")}
_DONT_GENERAL = _DONT + ("cannot", "can not", "cant", "must not", "mustnt", "must never",
                         "should not", "shouldnt", "should never", "may not", "do not ever",
                         "dont ever", "never ever", "are not allowed to", "is not allowed to",
                         "not allowed to", "are forbidden to", "is forbidden to", "you cant",
                         "you cannot", "you must not", "you should not", "you may not")
_PASSIVE_AVOID = tuple(f"{be} {what}" for be in ("must be", "should be", "is to be", "are to be",
                                                  "has to be", "have to be", "needs to be",
                                                  "need to be", "is", "are", "will be")
                       for what in ("avoided", "off limits", "forbidden", "prohibited",
                                    "banned", "out of bounds", "not allowed",
                                    "avoided at all times",
                                    "never visited", "not visited", "never entered",
                                    "not entered")) + tuple(
    f"{modal} {neg} be {verb}" for modal in ("must", "should", "can", "may", "will", "is to")
    for neg in ("not", "never") for verb in ("visited", "entered", "reached", "approached",
                                             "touched", "crossed"))
_CANONICAL: dict[str, str] = {
    **{p: "avoid" for p in (*_AVOID_VERBS, *_KEEP_AWAY, *_PASSIVE_AVOID,
                            *(f"{d} {e}" for d in _DONT_GENERAL for e in _ENTRY_VERBS),
                            "steer clear of", "stay clear of", "keep clear of", "keep out of",
                            "stay out of", "keep off", "stay off")},
    **{p: "go" for p in ("fly", "flies", "flying", "flew", "flown", "head", "heads", "heading",
                         "headed", "head over", "travel", "travels", "traveling",
                         "travelling", "traveled", "travelled", "move", "moves", "moving",
                         "proceed", "proceeds", "proceeding", "navigate", "navigates",
                         "navigating", "walk", "walking", "drive", "driving", "goes", "going",
                         "went", "make your way", "make way", "find your way", "journey",
                         "advance", "cruise", "hurry", "rush", "come", "comes", "coming")},
    **{p: "visit" for p in ("visits", "visiting", "visited", "reach", "reaches", "reaching",
                            "reached", "arrive at", "arrives at", "arriving at", "arrive in",
                            "get to", "gets to", "getting to", "make it to", "stop by",
                            "drop by", "swing by", "call at", "check out", "go see",
                            "tour", "explore", "inspect", "pay a visit to", "go visit",
                            "go and visit",
                            "stop in at", "pop by", "drop in at", "a visit to", "visit to")},
    **{p: "then" for p in ("and then", "after that", "afterwards", "afterward", "after this",
                           "subsequently", "thereafter", "later on", "and later", "once done",
                           "when done", "once finished", "when finished", "and after that")},
    **{p: "repeatedly" for p in ("forever", "indefinitely", "infinitely often",
                                 "infinitely many times", "infinitely", "endlessly",
                                 "perpetually", "over and over", "over and over again",
                                 "again and again", "continuously", "continually",
                                 "constantly", "repeatedly", "without end", "nonstop",
                                 "non stop", "all the time", "periodically", "regularly",
                                 "time and again", "ceaselessly", "on repeat", "in a loop",
                                 "on a loop", "round and round", "endless", "infinite times")},
    **{p: "patrol" for p in ("patrols", "patrolling", "patrolled", "back and forth",
                             "to and fro", "back and forward")},
    **{p: "stay" for p in ("stays", "staying", "remain", "remains", "remaining", "wait",
                           "waits", "waiting", "linger", "lingering", "hover", "hovering",
                           "loiter", "loitering", "hang around", "hold position",
                           "hold your position", "keep your position")},
    **{p: "until" for p in ("till", "til", "untill", "up until", "up till", "until after")},
    **{p: "before" for p in ("prior to", "ahead of", "earlier than", "sooner than",
                             "beforehand")},
    **{p: "whenever" for p in ("every time", "each time", "any time", "anytime",
                               "each and every time", "every single time", "whenever")},
    **{p: "immediately" for p in ("right away", "straight away", "straightaway", "directly",
                                  "at once", "promptly", "instantly", "without delay",
                                  "immediately")},
    **{p: "immediately after" for p in ("right after", "straight after", "just after",
                                        "directly after", "immediately after")},
    **{p: "anyorder" for p in ("in any order", "in whatever order", "in no particular order",
                               "in any sequence", "order does not matter",
                               "the order does not matter", "order doesnt matter",
                               "the order doesnt matter", "regardless of order",
                               "regardless of the order", "in random order",
                               "no matter the order", "whichever order", "in an arbitrary order",
                               "in arbitrary order", "any order")},
    **{p: "inorder" for p in ("in this order", "in that order", "in the given order",
                              "in the order given", "in order", "in sequence", "sequentially",
                              "one after another", "one after the other", "in the same order",
                              "in the order listed", "in the listed order", "respectively",
                              "in this sequence", "in that sequence", "in the exact order",
                              "in this exact order", "in that exact order")},
    **{p: "atmost" for p in ("at most", "at the most", "no more than", "not more than",
                             "no greater than", "up to", "a maximum of", "maximum of",
                             "maximum", "max", "not exceeding", "no more often than")},
    **{p: "atleast" for p in ("at least", "at the least", "no less than", "not less than",
                              "no fewer than", "not fewer than", "a minimum of", "minimum of",
                              "minimum", "min")},
    **{p: "morethan" for p in ("more than", "more often than", "in excess of")},
    **{p: "lessthan" for p in ("less than", "fewer than", "less often than")},
    **{p: "exactly" for p in ("precisely", "exactly", "strictly", "no more and no less",
                              "no more no less", "no less and no more")},
    **{p: "2 times" for p in ("twice", "two times")},
    **{p: "3 times" for p in ("thrice", "three times")},
    **{p: "1 times" for p in ("one time", "a single time", "only one time", "a single visit")},
    **{p: "or" for p in ("or else", "alternatively")},
    **{p: "times" for p in ("time", "occasions")},
}
"""The general parser's canonical words: phrases that mean one thing (ways of saying "keep
away from", "go", "visit", "then", "forever", "at most" ...) each become one word, so that an
instruction worded as no training row was still reads as a known one. Written from English
usage, never from an evaluation set. "fly over X" stays an avoid phrase (it is read before
"over" alone, longest phrase first)."""
_CANONICAL_TABLE = {tuple(words(k)): tuple(words(v)) for k, v in _CANONICAL.items()}
_LONGEST_CANONICAL = max(map(len, _CANONICAL_TABLE))


def canonical_words(ws: Sequence[str]) -> list[str]:
    """Number words as digits ("three" -> "3", "2nd" -> "2"), then every `_CANONICAL` phrase
    (longest first) as its canonical word(s)."""
    ws = [_NUMBERS.get(w, _ORDINAL_DIGITS.get(w, w)) for w in ws]
    return replace_phrases(ws, _CANONICAL_TABLE, _LONGEST_CANONICAL)


TEXT_FORMS = {"avoid": canonical_avoid, "canonical": canonical_words}
"""How a model reads the words between mentions: the city models' "avoid" (only ways of saying
"keep away from" are merged) or the general model's "canonical"."""


def allowed_edits(key: str) -> int:
    """Typos tolerated in a key of this length: none below 4 characters, 1 up to 7, else 2."""
    n = len(key)
    return 0 if n < _MIN_FUZZY_CHARS else 1 if n < 8 else 2


def _deletions(key: str, depth: int) -> set[str]:
    """Every string obtained by deleting up to `depth` characters from key."""
    out = {key}
    for d in range(1, depth + 1):
        out.update("".join(c for i, c in enumerate(key) if i not in drop)
                   for drop in combinations(range(len(key)), d))
    return out


def osa_distance(a: str, b: str) -> int:
    """Optimal string alignment distance (Levenshtein plus adjacent transpositions)."""
    rows = [list(range(len(b) + 1))]
    for i in range(1, len(a) + 1):
        row = [i] + [0] * len(b)
        for j in range(1, len(b) + 1):
            row[j] = min(rows[-1][j] + 1, row[j - 1] + 1, rows[-1][j - 1] + (a[i - 1] != b[j - 1]))
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                row[j] = min(row[j], rows[-2][j - 2] + 1)
        rows.append(row)
    return rows[-1][-1]


def _digits(key: str) -> str:
    return "".join(c for c in key if c.isdigit())


def _stem(key: str) -> str:
    return "".join(c for c in key if not c.isdigit())


def _digits_for_numbers(ws: Sequence[str]) -> list[str]:
    return [_NUMBERS.get(w, w) for w in ws]


@dataclass(frozen=True)
class Mention:
    """Words [start, end) of the instruction name the landmark with this proposition."""

    start: int
    end: int
    proposition: str
    edits: int
    partial: bool


@dataclass(frozen=True)
class _Key:
    proposition: str
    n_words: int
    partial: bool


class LandmarkMatcher:
    """Finds landmark mentions in word sequences; built from {proposition: [name, alias, ...]}."""

    def __init__(self, names: Mapping[str, Sequence[str]]):
        self.propositions = list(names)
        full: dict[str, set[str]] = {}  # joined key -> propositions it names in full
        spans: dict[str, set[str]] = {}  # joined key -> propositions whose name contains it
        n_words: dict[str, int] = {}
        for prop, variants in names.items():
            for variant in variants:
                ws = _digits_for_numbers(words(variant))
                for trimmed in {tuple(ws), tuple(w for w in ws if w != "the")}:
                    if trimmed:
                        full.setdefault("".join(trimmed), set()).add(prop)
                        n_words["".join(trimmed)] = len(trimmed)
                for i in range(len(ws)):
                    for j in range(i + 1, len(ws) + 1):
                        part = ws[i:j]
                        if all(w in _STOPWORDS for w in part) or len("".join(part)) < 3:
                            continue
                        spans.setdefault("".join(part), set()).add(prop)
                        n_words.setdefault("".join(part), len(part))
        self._keys: dict[str, _Key] = {}
        for key, props in spans.items():
            if len(props) == 1 and key not in full:
                self._keys[key] = _Key(next(iter(props)), n_words[key], partial=True)
        for key, props in full.items():
            if len(props) == 1:  # a name shared by two landmarks identifies neither
                self._keys[key] = _Key(next(iter(props)), n_words[key], partial=False)
        stems: dict[str, set[str]] = {}
        for key, info in self._keys.items():
            stems.setdefault(_stem(key), set()).add(info.proposition)
        self._numbered = {stem for stem, props in stems.items() if len(props) > 1}
        """Name stems (digits left out) that only a number tells apart: Records Storage 1, 2."""
        self._index: dict[str, set[str]] = {}
        for key in self._keys:
            for variant in _deletions(key, allowed_edits(key)):
                self._index.setdefault(variant, set()).add(key)
        self.max_words = max((k.n_words for k in self._keys.values()), default=1) + 1
        self.max_chars = max((len(k) for k in self._keys), default=0) + 2
        self._lookup = lru_cache(maxsize=1 << 16)(self._lookup_uncached)

    @classmethod
    def from_landmarks(cls, landmarks: Iterable[tuple[str, Sequence[str]]]) -> "LandmarkMatcher":
        """Build from (proposition, names) pairs, e.g. an environment's landmarks + aliases."""
        table: dict[str, list[str]] = {}
        for prop, variants in landmarks:
            table.setdefault(prop, []).extend(variants)
        return cls(table)

    def _lookup_uncached(self, query: str, single_word: bool) -> tuple[str, int] | None:
        """The closest key to a joined n-gram within its typo allowance, as (key, edits)."""
        if query in self._keys:
            return query, 0
        budget = allowed_edits(query)
        if budget == 0 or (single_word and query in _STOPWORDS):
            return None
        candidates: set[str] = set()
        for variant in _deletions(query, 1):  # keys are indexed with up to 2 deletions
            candidates.update(self._index.get(variant, ()))
        best, tied = None, set()
        for key in sorted(candidates):
            if _digits(query) and _digits(query) != _digits(key) \
                    and (not _digits(key) or _stem(key) in self._numbered):
                continue  # "4 west tower" is not West Tower, nor "storage 1" "storage 2"
                # ("P-13137" is a slip for the one "P-131317", "Mad Mex" for "Mad4Mex")
            d = osa_distance(query, key)
            if d <= min(budget, self._edits(key)):
                if best is None or d < best[1]:
                    best, tied = (key, d), {self._keys[key].proposition}
                elif d == best[1]:
                    tied.add(self._keys[key].proposition)
        return best if len(tied) <= 1 else None  # as near two landmarks: neither is meant

    def _edits(self, key: str) -> int:
        """Typos a key tolerates: a short one-word part of a name none ("back" is no typo of
        the "Bank" in "Lodanbel Bank Pharmacy"; words that short are mostly plain words)."""
        info = self._keys[key]
        if info.partial and info.n_words == 1 and len(key) < _MIN_PARTIAL_FUZZY_CHARS:
            return 0
        return allowed_edits(key)

    def find(self, ws: Sequence[str]) -> list[Mention]:
        """Non-overlapping mentions, preferring longer spans (a leading article not counted:
        "the National Theatre" is "National Theatre", not "the National" Library), then full
        names, then fewer typos. Number words read as digits ("storage two" names "Storage #2")."""
        ws = _digits_for_numbers(ws)
        hits: dict[tuple[int, int], Mention] = {}
        for i in range(len(ws)):
            joined = ""
            for j in range(i + 1, min(len(ws), i + self.max_words) + 1):
                joined += ws[j - 1]
                if len(joined) > self.max_chars:
                    break
                if ws[i] in _STOPWORDS and j - i > 1:  # "the water" is no typo of "theater"
                    hit = (joined, 0) if joined in self._keys else None
                else:
                    hit = self._lookup(joined, j - i == 1)
                if hit is None:
                    continue
                key, edits = hit
                info = self._keys[key]
                hits[i, j] = Mention(i, j, info.proposition, edits, info.partial)
        found = [((-(m.end - m.start - (ws[m.start] in _ARTICLES)), -(m.end - m.start),
                   m.partial, m.edits, m.start), m)
                 for m in hits.values() if not _takes_a_word_of_another_name(m, hits)]
        taken = [False] * len(ws)
        chosen: list[Mention] = []
        for _, m in sorted(found, key=lambda item: item[0]):
            if not any(taken[m.start:m.end]):
                taken[m.start:m.end] = [True] * (m.end - m.start)
                chosen.append(m)
        return sorted(chosen, key=lambda m: m.start)


def _takes_a_word_of_another_name(mention: Mention,
                                  hits: Mapping[tuple[int, int], Mention]) -> bool:
    """Whether the mention is a full name plus, read as a typo, a neighbouring word that is part
    of another landmark's name: in "Diner 6, Garden 7" the span "6 Garden 7" is one deletion from
    "Garden 7", but the 6 is Diner 6's. (A neighbouring plain word, as the "and" of "Student
    Center and", stays in the mention, as the trained models read it.)"""
    for inner, word in (((mention.start + 1, mention.end), mention.start),
                        ((mention.start, mention.end - 1), mention.end - 1)):
        name = hits.get(inner)
        if name is not None and name.proposition == mention.proposition \
                and not name.partial and name.edits < mention.edits \
                and any(m.start <= word < m.end and m.proposition != mention.proposition
                        for m in hits.values()):
            return True
    return False


@dataclass(frozen=True)
class EncodedText:
    """An instruction as the encoder sees it: words with each mention collapsed to LANDMARK_TOKEN,
    the proposition at each position (None for ordinary words), and a per-position flag telling
    whether the mention was inexact (a typo or a partial name)."""

    tokens: tuple[str, ...]
    landmarks: tuple[str | None, ...]
    inexact: tuple[bool, ...]

    @property
    def mentioned(self) -> list[str]:
        """Mentioned propositions in order of first mention."""
        return list(dict.fromkeys(p for p in self.landmarks if p is not None))


def encode_text(text: str, matcher: LandmarkMatcher, form: str = "avoid") -> EncodedText:
    """Normalise an instruction, replace landmark mentions by placeholders and the words between
    them by their canonical form (`TEXT_FORMS[form]`)."""
    canonical = TEXT_FORMS[form]
    ws = words(text)
    tokens: list[str] = []
    landmarks: list[str | None] = []
    inexact: list[bool] = []
    position = 0

    def ordinary(between: Sequence[str]) -> None:
        plain = canonical(between)
        tokens.extend(plain)
        landmarks.extend([None] * len(plain))
        inexact.extend([False] * len(plain))

    for m in matcher.find(ws):
        ordinary(ws[position:m.start])
        tokens.append(LANDMARK_TOKEN)
        landmarks.append(m.proposition)
        inexact.append(m.partial or m.edits > 0)
        position = m.end
    ordinary(ws[position:])
    return EncodedText(tuple(tokens), tuple(landmarks), tuple(inexact))
