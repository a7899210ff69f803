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

_MIN_FUZZY_CHARS = 4


_ABBREVIATIONS = {"street": "st", "avenue": "ave", "road": "rd", "saint": "st",
                  "centre": "center", "theatre": "theater", "and": "&"}
"""Spellings that name the same thing, reduced to one form so "36th Street" reads "36th St"."""


def words(text: str) -> list[str]:
    """Lower-case ASCII words; apostrophes vanish ("Toscanini's" -> "toscaninis"), other
    punctuation separates ("Busch-Reisinger" -> "busch", "reisinger") except "&", which is the
    word "and"; common abbreviations are expanded to one form ("street" -> "st")."""
    ascii_text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode()
    ascii_text = re.sub(r"['\u2019`]", "", ascii_text.lower())
    return [_ABBREVIATIONS.get(w, w) for w in re.findall(r"[a-z0-9]+|&", ascii_text)]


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


def canonical_avoid(ws: Sequence[str]) -> list[str]:
    """The words with every `AVOID_PHRASES` phrase (longest first) replaced by "avoid"."""
    out: list[str] = []
    i = 0
    while i < len(ws):
        for n in range(min(_LONGEST_AVOID, len(ws) - i), 0, -1):
            if tuple(ws[i:i + n]) in AVOID_PHRASES:
                out.append("avoid")
                i += n
                break
        else:
            out.append(ws[i])
            i += 1
    return out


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
                ws = words(variant)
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
        best = None
        for key in sorted(candidates):
            d = osa_distance(query, key)
            if d <= min(budget, allowed_edits(key)) and (best is None or d < best[1]):
                best = (key, d)
        return best

    def find(self, ws: Sequence[str]) -> list[Mention]:
        """Non-overlapping mentions, preferring longer spans, then full names, then fewer typos."""
        found: list[tuple[tuple, Mention]] = []
        for i in range(len(ws)):
            joined = ""
            for j in range(i + 1, min(len(ws), i + self.max_words) + 1):
                joined += ws[j - 1]
                if len(joined) > self.max_chars:
                    break
                hit = self._lookup(joined, j - i == 1)
                if hit is None:
                    continue
                key, edits = hit
                info = self._keys[key]
                mention = Mention(i, j, info.proposition, edits, info.partial)
                found.append(((-(j - i), info.partial, edits, i), mention))
        taken = [False] * len(ws)
        chosen: list[Mention] = []
        for _, m in sorted(found, key=lambda item: item[0]):
            if not any(taken[m.start:m.end]):
                taken[m.start:m.end] = [True] * (m.end - m.start)
                chosen.append(m)
        return sorted(chosen, key=lambda m: m.start)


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


def encode_text(text: str, matcher: LandmarkMatcher) -> EncodedText:
    """Normalise an instruction, replace landmark mentions by placeholders and the words between
    them by their canonical form (`canonical_avoid`)."""
    ws = words(text)
    tokens: list[str] = []
    landmarks: list[str | None] = []
    inexact: list[bool] = []
    position = 0

    def ordinary(between: Sequence[str]) -> None:
        plain = canonical_avoid(between)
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
