"""Do two formulas mean the same? LTLf equivalence, decided by MONA through ltlf2dfa.

Used to score parses against reference formulas (`ltl-eval --patterns`) and to tell whether
the parser's readings of an instruction differ in meaning (/ltl/result "alternatives" and
"ambiguous"), where two readings that give the drone the same mission count as one
(`fly_alike`: the flight stops the first time the task is met).
Two cheap steps come first: formulas that `ltl.simplify` makes equal are equivalent, and a
random trace that one accepts and the other rejects (checked with `ltl.accepts`, itself checked
against MONA in the tests) proves they are not. Then the two are progressed side by side over
every letter (`progression_equivalent`, the product of their progression automata, explored up
to MAX_PROGRESSIONS steps): it decides most pairs, the counting chains ("at most five times")
on which MONA aborts among them. Only what is left goes to MONA, which decides: f and g are
equivalent exactly when !(f <-> g) is unsatisfiable on non-empty finite traces (every flight
has a first state; `ltl.accepts` takes no empty trace).
Without the `mona` binary the trace search's verdict stands (no witness found: equivalent).

On-map equivalence (``exclusive=True``): equivalence on the traces a map with exclusive
propositions can produce (`Environment.exclusive_propositions`: on an OSM map a state is one
Voronoi cell, so at most one landmark holds at each step). Every step then reads letters with at
most one of the formulas' propositions: the random traces, the progressions' letters, and MONA,
which is asked !(f <-> g) under G of every pairwise !(p & q). `F (a & F b)` and
`F (a & X F b)` differ only where a and b hold at once: strictly two meanings, on such a map
one flight. (`G (a -> X G !b)` and `G (a -> G !b)` differ on-map too: X
is strong on finite traces, so only the second holds on a flight that ends at a.) Recurrences
(`ltl.semantics` INFINITE: G F a, G (a -> F b)) are compared strictly even then: they are flown
on lassos, and on finite traces G F a says "a at the last step", so any patrol of two places
would be unsatisfiable on such a map and "equal" to every other. Strict LTLf equivalence stays
the default.
"""
from __future__ import annotations

import itertools
import random
import shutil
import subprocess
import tempfile
from functools import lru_cache
from typing import Sequence

from ltl_planner_node import ltl
from ltl_planner_node.planner import avoided

MONA_AVAILABLE = shutil.which("mona") is not None
TRACE_TRIES = 300
MAX_PROGRESSIONS = 20000
"""How many progression steps `progression_equivalent` takes before giving up (about a
second at worst, on a shared core): pairs reached times letters."""
MONA_TIMEOUT_S = 30.0
"""How long MONA may take to decide one equivalence by default (ltlf2dfa's own limit)."""


def to_ltlf2dfa(f: ltl.Formula, atoms: dict[str, str]) -> str:
    """ltlf2dfa's concrete syntax, fully parenthesised; ``atoms`` renames our propositions.
    Weak until and strong release, which ltlf2dfa lacks, are written out: a W b = (a U b) | G a,
    a M b = b U (a & b)."""
    if isinstance(f, str):
        return atoms[f]
    if len(f) == 1:
        return f[0]
    op, args = f[0], [to_ltlf2dfa(a, atoms) for a in f[1:]]
    if op in ltl.UNARY:
        return f"{op}({args[0]})"
    if op == "W":
        return f"((({args[0]}) U ({args[1]})) | G({args[0]}))"
    if op == "M":
        return f"(({args[1]}) U (({args[0]}) & ({args[1]})))"
    return "(" + f" {op} ".join(f"({a})" for a in args) + ")"


def _letters(props: Sequence[str], rng: random.Random, exclusive: bool) -> frozenset[str]:
    """A random letter: each proposition with probability 0.3, or (exclusive) none or one."""
    if exclusive:
        pick = rng.randrange(len(props) + 1)
        return frozenset(props[pick:pick + 1])
    return frozenset(p for p in props if rng.random() < 0.3)


def all_letters(props: Sequence[str], exclusive: bool = False) -> list[frozenset[str]]:
    """Every letter over props: each subset, or (exclusive) the empty set and the singletons."""
    most = min(1, len(props)) if exclusive else len(props)
    return [frozenset(c) for k in range(most + 1) for c in itertools.combinations(props, k)]


def distinguishing_trace(f: ltl.Formula, g: ltl.Formula, tries: int = TRACE_TRIES,
                         seed: int = 0, exclusive: bool = False) -> list[frozenset[str]] | None:
    """A trace accepted by exactly one of f and g, from random traces of up to 10 states
    over their propositions (exclusive: at most one of them per state; None: none found).
    A trace on which either's progression grows past the limits (`ltl.ProgressionTooLarge`)
    shows nothing and is passed over: a decoded reading may do that, and the later steps of
    `equivalent` decide the pair."""
    props = sorted(ltl.propositions(f) | ltl.propositions(g))
    rng = random.Random(seed)
    for i in range(tries):
        trace = [_letters(props, rng, exclusive) for _ in range(1 + i % 10)]
        try:
            if ltl.accepts(f, trace) != ltl.accepts(g, trace):
                return trace
        except ltl.ProgressionTooLarge:
            continue
    return None


def progression_equivalent(f: ltl.Formula, g: ltl.Formula, max_steps: int = MAX_PROGRESSIONS,
                           exclusive: bool = False, stop_when_met: bool = False) -> bool | None:
    """Whether f and g accept the same finite traces, decided by progressing both over every
    letter (`all_letters` of their propositions) from every pair of progressions reached: they
    differ exactly when some reached pair disagrees on a trace ending with some letter
    (`ltl.holds_at_end`). With ``stop_when_met``, whether they accept the same *first-met*
    traces (accepted, and no proper prefix accepted): a trace both accept is not extended.
    None when max_steps steps leave it undecided."""
    letters = all_letters(sorted(ltl.propositions(f) | ltl.propositions(g)), exclusive)
    start = (ltl.simplify(f), ltl.simplify(g))
    seen, frontier = {start}, [start]
    while frontier:
        if len(seen) * len(letters) > max_steps:
            return None
        a, b = frontier.pop()
        for letter in letters:
            met = ltl.holds_at_end(a, letter)
            if met != ltl.holds_at_end(b, letter):
                return False
            if met and stop_when_met:
                continue
            try:
                pair = (ltl.progress(a, letter), ltl.progress(b, letter))
            except ltl.ProgressionTooLarge:
                return None  # undecided here; MONA decides
            if pair[0] == pair[1] or pair in seen:
                continue
            seen.add(pair)
            frontier.append(pair)
    return True


def mona_output(formula_text: str, timeout_s: float = MONA_TIMEOUT_S) -> str:
    """MONA's DFA output for a formula in ltlf2dfa syntax. The MONA program goes to a file of
    its own: ltlf2dfa's `to_dfa` writes every formula to one file in its package folder, where
    two processes (the parser node, ltl-eval, the tests) would read each other's automata.
    TimeoutError when MONA gives no answer within `timeout_s` (MONA is stopped), RuntimeError
    when it fails."""
    from ltlf2dfa.base import MonaProgram
    from ltlf2dfa.parser.ltlf import LTLfParser
    program = MonaProgram(LTLfParser()(formula_text)).mona_program()
    with tempfile.NamedTemporaryFile("w", suffix=".mona") as file:
        file.write(program)
        file.flush()
        try:
            done = subprocess.run(["mona", "-q", "-u", "-w", file.name], capture_output=True,
                                  text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired as exc:
            raise TimeoutError(f"MONA gave no automaton in {timeout_s:g} s for "
                               f"{formula_text[:80]}...") from exc
    if done.returncode != 0:
        raise RuntimeError(f"MONA failed ({done.returncode}): {done.stdout.strip()[-300:]}")
    return done.stdout


def exclusive_constraint(atoms: Sequence[str]) -> str:
    """ltlf2dfa text: at every step at most one of the atoms holds ("true" for fewer than 2)."""
    pairs = [f"!({p} & {q})" for p, q in itertools.combinations(atoms, 2)]
    return f"G({' & '.join(pairs)})" if pairs else "true"


@lru_cache(maxsize=4096)
def mona_equivalent(f: ltl.Formula, g: ltl.Formula, timeout_s: float = MONA_TIMEOUT_S,
                    exclusive: bool = False) -> bool:
    """MONA's verdict: whether !(f <-> g) is unsatisfiable on non-empty finite traces
    (exclusive: on those with at most one of their propositions per step; MONA's automata also
    read the empty word, on which G x holds and F x does not: asked without F(true), it calls
    G F a and F (G F a) different, though no flight tells them apart).
    False when MONA gives none within `timeout_s` (not shown equivalent: scored a miss, kept
    as a distinct reading), and so when MONA aborts (signal 6, on automata too big for its
    tables: the six-visit chains of "at most five times")."""
    props = sorted(ltl.propositions(f) | ltl.propositions(g))
    atoms = {p: f"p{i}" for i, p in enumerate(props)}
    constraint = f" & {exclusive_constraint(list(atoms.values()))}" if exclusive else ""
    text = (f"F(true){constraint} & "
            f"!(({to_ltlf2dfa(f, atoms)}) <-> ({to_ltlf2dfa(g, atoms)}))")
    try:
        return "Formula is unsatisfiable" in mona_output(text, timeout_s)
    except (TimeoutError, RuntimeError):
        return False


def equivalent(f: ltl.Formula | str, g: ltl.Formula | str,
               timeout_s: float = MONA_TIMEOUT_S, exclusive: bool = False) -> bool:
    """Whether two formulas (or their postfix) accept the same finite traces; with
    ``exclusive``, the same traces among those with at most one of their propositions per step
    (on-map equivalence, for an environment whose `exclusive_propositions` is true; a pair
    with a recurrence is compared strictly, see the module docstring). MONA, asked last, gets
    `timeout_s`; with 0 it is not asked, and a pair the cheap steps leave open is not shown
    equivalent (False)."""
    f = ltl.parse_postfix(f) if isinstance(f, str) else f
    g = ltl.parse_postfix(g) if isinstance(g, str) else g
    exclusive = exclusive and ltl.semantics(f) == ltl.semantics(g) == ltl.FINITE
    if ltl.simplify(f) == ltl.simplify(g):
        return True
    if distinguishing_trace(f, g, exclusive=exclusive) is not None:
        return False
    decided = progression_equivalent(f, g, exclusive=exclusive)
    if decided is not None:
        return decided
    if not MONA_AVAILABLE:
        return True
    return timeout_s > 0 and mona_equivalent(f, g, timeout_s, exclusive)


def fly_alike(f: ltl.Formula | str, g: ltl.Formula | str, timeout_s: float = MONA_TIMEOUT_S,
              exclusive: bool = False, start: str | None = None) -> bool:
    """Whether two readings give the drone the same mission: `equivalent` (strictly, or on the
    map with ``exclusive``), or finite tasks with the same first-met traces and the same
    avoided landmarks. The planner stops a flight the first time its task is met, so only
    first-met traces are ever flown (`progression_equivalent(..., stop_when_met=True)`), and the
    bridge puts each top-level `G !x` on the vehicle as a fence (`planner.avoided`), so two
    readings with the same of both fly the same from every start: "go to X" and "end at X"
    (`F x`, `F G x`), or `F (a & F b)` and `F (a & F G b)`. A pair the progression leaves
    undecided counts as two missions; recurrences (flown on lassos) only by `equivalent`.
    With ``start`` (a proposition), only flights that start there are compared."""
    f = ltl.parse_postfix(f) if isinstance(f, str) else f
    g = ltl.parse_postfix(g) if isinstance(g, str) else g
    if start is not None:
        f, g = ("&", start, f), ("&", start, g)
    if equivalent(f, g, timeout_s, exclusive):
        return True
    return (ltl.semantics(f) == ltl.semantics(g) == ltl.FINITE and avoided(f) == avoided(g)
            and progression_equivalent(f, g, exclusive=exclusive, stop_when_met=True) is True)


def named_start(f: ltl.Formula | str, g: ltl.Formula | str) -> str | None:
    """The one start the two readings name between them: the proposition of their top-level
    conjuncts that are bare propositions ("from A go to B": `a & F b`), None if none or two."""
    def anchors(h: ltl.Formula) -> set[str]:
        h = ltl.parse_postfix(h) if isinstance(h, str) else h
        if isinstance(h, str):
            return {h}
        return set().union(*map(anchors, h[1:])) if h[0] == "&" else set()
    found = anchors(f) | anchors(g)
    return next(iter(found)) if len(found) == 1 else None
