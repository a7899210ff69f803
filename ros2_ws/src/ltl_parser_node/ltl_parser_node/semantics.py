"""Do two formulas mean the same? LTLf equivalence, decided by MONA through ltlf2dfa.

Used to score parses against reference formulas (`ltl-eval --patterns`) and to tell whether
the parser's two best readings of an instruction differ in meaning (/ltl/result "ambiguous").
Two cheap steps come first: formulas that `ltl.simplify` makes equal are equivalent, and a
random trace that one accepts and the other rejects (checked with `ltl.accepts`, itself checked
against MONA in the tests) proves they are not. Only what survives both goes to MONA, which
decides: f and g are equivalent exactly when !(f <-> g) is unsatisfiable on finite traces.
Without the `mona` binary the trace search's verdict stands (no witness found: equivalent).
"""
from __future__ import annotations

import fcntl
import random
import shutil
from functools import lru_cache
from pathlib import Path
from typing import Sequence

from ltl_planner_node import ltl

MONA_AVAILABLE = shutil.which("mona") is not None
TRACE_TRIES = 300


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


def _letters(props: Sequence[str], rng: random.Random) -> frozenset[str]:
    return frozenset(p for p in props if rng.random() < 0.3)


def distinguishing_trace(f: ltl.Formula, g: ltl.Formula, tries: int = TRACE_TRIES,
                         seed: int = 0) -> list[frozenset[str]] | None:
    """A trace accepted by exactly one of f and g, from random traces of up to 10 states
    over their propositions (None: none found)."""
    props = sorted(ltl.propositions(f) | ltl.propositions(g))
    rng = random.Random(seed)
    for i in range(tries):
        trace = [_letters(props, rng) for _ in range(1 + i % 10)]
        if ltl.accepts(f, trace) != ltl.accepts(g, trace):
            return trace
    return None


def mona_output(formula_text: str) -> str:
    """MONA's DFA output for a formula in ltlf2dfa syntax. ltlf2dfa writes every formula to one
    fixed file in its package folder, so two processes (the parser node, ltl-eval, the tests)
    would read each other's automata: an exclusive lock beside that file serialises them.
    TimeoutError when MONA gives no answer (ltlf2dfa stops it after 30 s and returns False)."""
    from ltlf2dfa import ltlf2dfa as backend
    from ltlf2dfa.parser.ltlf import LTLfParser
    formula = LTLfParser()(formula_text)
    with open(Path(backend.PACKAGE_DIR) / "automa.mona.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        output = formula.to_dfa(mona_dfa_out=True)
    if not isinstance(output, str):
        raise TimeoutError(f"MONA gave no automaton for {formula_text[:80]}...")
    return output


@lru_cache(maxsize=4096)
def mona_equivalent(f: ltl.Formula, g: ltl.Formula) -> bool:
    """MONA's verdict: whether !(f <-> g) is unsatisfiable on finite traces; False when MONA
    gives none in time (not shown equivalent: scored a miss, kept as a distinct reading)."""
    props = sorted(ltl.propositions(f) | ltl.propositions(g))
    atoms = {p: f"p{i}" for i, p in enumerate(props)}
    text = f"!(({to_ltlf2dfa(f, atoms)}) <-> ({to_ltlf2dfa(g, atoms)}))"
    try:
        return "Formula is unsatisfiable" in mona_output(text)
    except TimeoutError:
        return False


def equivalent(f: ltl.Formula | str, g: ltl.Formula | str) -> bool:
    """Whether two formulas (or their postfix) accept the same finite traces."""
    f = ltl.parse_postfix(f) if isinstance(f, str) else f
    g = ltl.parse_postfix(g) if isinstance(g, str) else g
    if ltl.simplify(f) == ltl.simplify(g):
        return True
    if distinguishing_trace(f, g) is not None:
        return False
    return mona_equivalent(f, g) if MONA_AVAILABLE else True
