"""An independent LTLf reference: our formulas printed in ltlf2dfa's syntax, compiled to a DFA
by MONA, and run over traces. Used to check our progression semantics, never by the product."""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Iterable, Sequence

from ltl_parser_node.semantics import MONA_AVAILABLE, mona_output, to_ltlf2dfa
from ltl_planner_node import ltl


@dataclass
class Dfa:
    variables: list[str]
    initial: int
    accepting: frozenset[int]
    edges: dict[int, list[tuple[str, int]]]  # state -> [(bit pattern with X, next state)]

    def step(self, state: int, true_vars: set[str]) -> int:
        bits = "".join("1" if v in true_vars else "0" for v in self.variables)
        for pattern, target in self.edges[state]:
            if all(p in ("X", b) for p, b in zip(pattern, bits)):
                return target
        raise ValueError(f"no MONA transition from state {state} on {bits}")

    def accepts(self, trace: Sequence[Iterable[str]]) -> bool:
        """Whether the DFA accepts a trace of sets of MONA variable names."""
        # MONA's initial state is a pre-initial one, left on any letter before position 0.
        state = self.step(self.initial, set())
        for letter in trace:
            state = self.step(state, set(letter))
        return state in self.accepting


class ReferenceFormula:
    """One of our formulas compiled by ltlf2dfa/MONA, to be asked about traces of our states."""

    def __init__(self, f: ltl.Formula):
        self.atoms = {p: f"p{i}" for i, p in enumerate(sorted(ltl.propositions(f)))}
        self.dfa = mona_dfa(to_ltlf2dfa(f, self.atoms))

    def accepts(self, trace: Sequence[Iterable[str]]) -> bool:
        return self.dfa.accepts([{self.atoms[p].upper() for p in state if p in self.atoms}
                                 for state in trace])


def mona_dfa(formula_text: str) -> Dfa:
    """The DFA of a formula in ltlf2dfa syntax, read from MONA's own output."""
    text = mona_output(formula_text)
    variables = re.search(r"free variables:([^\n]*)", text).group(1).split()
    initial = int(re.search(r"Initial state: (\d+)", text).group(1))
    accepting = frozenset(int(s) for s in re.search(r"Accepting states:([^\n]*)",
                                                    text).group(1).split())
    edges: dict[int, list[tuple[str, int]]] = {}
    for state, pattern, target in re.findall(r"State (\d+): ([01X]*) -> state (\d+)", text):
        edges.setdefault(int(state), []).append((pattern, int(target)))
    return Dfa(variables, initial, accepting, edges)
