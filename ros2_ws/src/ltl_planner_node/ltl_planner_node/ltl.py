"""The LTL formula language: the one home of tokens, forms, progression and the decoding grammar.

Formulas are plain hashable values so that they can key caches and search states:
a proposition is a ``str`` (``"at_central_railway_station"``), ``TRUE``/``FALSE`` are 1-tuples,
and an operator node is a tuple ``(op, operand, ...)``. ``&`` and ``|`` are n-ary.

* ``parse_postfix`` builds the formula exactly as written (binary ``&``/``|``), so
  ``to_postfix(parse_postfix(s)) == s`` for every well-formed ``s``.
* ``progress`` implements the paper's Table I with simplification (true/false absorption,
  and/or flattening, sorted de-duplicated operands), so progressed formulas stay small and
  canonical; it is memoised.
* ``accepts`` is finite-trace (LTLf) acceptance: X is the strong next, F/U need their target
  within the trace, G must hold through the last state.
"""
from __future__ import annotations

import re
from functools import lru_cache
from typing import Iterable, Mapping, Sequence, Union

# Propositions are made from landmark names by the map's naming function (one home for it).
from osm_map_server.propositions import PROPOSITION_PREFIX, proposition, slug  # noqa: F401

Formula = Union[str, tuple]

TRUE: tuple = ("true",)
FALSE: tuple = ("false",)
UNARY = ("!", "X", "F", "G")
BINARY = ("&", "|", "U")
OPERATORS = UNARY + BINARY
CONSTANTS = {"true": TRUE, "false": FALSE}
_PROPOSITION = re.compile(r"^at_[a-z0-9]+(?:_[a-z0-9]+)*$")


class LTLSyntaxError(ValueError):
    """A malformed postfix formula; ``position`` is the 0-based token index (None: whole input)."""

    def __init__(self, message: str, token: str | None = None, position: int | None = None):
        where = f" at token {position} {token!r}" if position is not None else ""
        super().__init__(f"{message}{where}")
        self.token = token
        self.position = position


# --------------------------------------------------------------------------- propositions

def is_proposition(token: str) -> bool:
    return bool(_PROPOSITION.match(token))


# --------------------------------------------------------------------------- constructors

@lru_cache(maxsize=None)
def _order_key(f: Formula) -> str:
    return to_postfix(f)


def _flatten(op: str, operands: Iterable[Formula]) -> list[Formula]:
    flat: list[Formula] = []
    for f in operands:
        if isinstance(f, tuple) and f[0] == op:
            flat.extend(f[1:])
        else:
            flat.append(f)
    return flat


def _junction(op: str, operands: Iterable[Formula]) -> Formula:
    unit, zero = (TRUE, FALSE) if op == "&" else (FALSE, TRUE)
    kept = set()
    for f in _flatten(op, operands):
        if f == zero:
            return zero
        if f != unit:
            kept.add(f)
    if any(("!", f) in kept for f in kept):
        return zero  # a and !a, or a or !a
    dual = "|" if op == "&" else "&"
    kept = {f for f in kept  # absorption: a & (a | b) = a, a | (a & b) = a
            if not (isinstance(f, tuple) and f[0] == dual and any(g in kept for g in f[1:]))}
    # a holds now, so F a holds and G a implies a: a & F a = a, a & G a = G a; dually
    # a | F a = F a, a | G a = a.
    weaker, stronger = ("F", "G") if op == "&" else ("G", "F")
    kept = {f for f in kept if not (isinstance(f, tuple) and f[0] == weaker and f[1] in kept)}
    kept = {f for f in kept if (stronger, f) not in kept}
    if not kept:
        return unit
    if len(kept) == 1:
        return kept.pop()
    return (op, *sorted(kept, key=_order_key))


def conj(*operands: Formula) -> Formula:
    """Simplified n-ary conjunction."""
    return _junction("&", operands)


def disj(*operands: Formula) -> Formula:
    """Simplified n-ary disjunction."""
    return _junction("|", operands)


def neg(f: Formula) -> Formula:
    """Simplified negation: !true = false, !!f = f, and pushed through F and G by their
    duality (!F f = G !f, !G f = F !f), so that negation stacks such as ! F ! F ! f fold."""
    if f == TRUE:
        return FALSE
    if f == FALSE:
        return TRUE
    if isinstance(f, tuple) and f[0] == "!":
        return f[1]
    if isinstance(f, tuple) and f[0] in ("F", "G"):
        return _temporal("G" if f[0] == "F" else "F", neg(f[1]))
    return ("!", f)


# --------------------------------------------------------------------------- postfix and infix

def tokenize(text: str | Sequence[str]) -> list[str]:
    return text.split() if isinstance(text, str) else list(text)


def parse_postfix(text: str | Sequence[str]) -> Formula:
    """Parse a postfix formula (operands first: 'a b F &' is a & F b), checking arity."""
    tokens = tokenize(text)
    if not tokens:
        raise LTLSyntaxError("empty formula")
    stack: list[Formula] = []
    for i, tok in enumerate(tokens):
        if tok in CONSTANTS:
            stack.append(CONSTANTS[tok])
        elif is_proposition(tok):
            stack.append(tok)
        elif tok in UNARY:
            if not stack:
                raise LTLSyntaxError(f"operator {tok} is missing its operand", tok, i)
            stack.append((tok, stack.pop()))
        elif tok in BINARY:
            if len(stack) < 2:
                raise LTLSyntaxError(f"operator {tok} needs two operands, has {len(stack)}", tok, i)
            right = stack.pop()
            stack.append((tok, stack.pop(), right))
        else:
            raise LTLSyntaxError("unknown token (expected an operator, true, false or at_<name>)",
                                 tok, i)
    if len(stack) != 1:
        raise LTLSyntaxError(f"{len(stack)} operands left over: the formula is not one expression "
                             f"(an operator is missing)")
    return stack[0]


def to_postfix(f: Formula) -> str:
    """Postfix string; n-ary & and | are written as a left fold of binary operators."""
    if isinstance(f, str):
        return f
    op = f[0]
    if len(f) == 1:
        return op
    if op in UNARY:
        return f"{to_postfix(f[1])} {op}"
    parts = [to_postfix(a) for a in f[1:]]
    out = f"{parts[0]} {parts[1]} {op}"
    for p in parts[2:]:
        out = f"{out} {p} {op}"
    return out


def to_infix(f: Formula) -> str:
    """Readable infix: '(at_a & F (at_b & F at_c)) & G !at_d'."""
    if isinstance(f, str):
        return f
    op = f[0]
    if len(f) == 1:
        return op
    if op in UNARY:
        return f"!{_wrapped(f[1])}" if op == "!" else f"{op} {_wrapped(f[1])}"
    return f" {op} ".join(_wrapped(a) for a in f[1:])


def _wrapped(f: Formula) -> str:
    """Infix of an operand, in parentheses when it is itself a binary expression."""
    s = to_infix(f)
    return f"({s})" if isinstance(f, tuple) and f[0] in BINARY else s


@lru_cache(maxsize=None)
def propositions(f: Formula) -> frozenset[str]:
    if isinstance(f, str):
        return frozenset((f,))
    return frozenset().union(*(propositions(a) for a in f[1:])) if len(f) > 1 else frozenset()


# --------------------------------------------------------------------------- semantics

def progress(f: Formula, state: Iterable[str]) -> Formula:
    """The formula that the rest of the trace must satisfy after a state (Table I)."""
    g = simplify(f)
    return _step(g, propositions(g) & frozenset(state))


@lru_cache(maxsize=1 << 20)
def _step(f: Formula, state: frozenset[str]) -> Formula:
    """One progression step, in the Boolean normal form that keeps progressions finite."""
    return _normal(_progress(f, state))


@lru_cache(maxsize=1 << 20)
def _progress(f: Formula, state: frozenset[str]) -> Formula:
    if isinstance(f, str):
        return TRUE if f in state else FALSE
    op = f[0]
    if len(f) == 1:
        return f
    if op == "!":
        return neg(_progress(f[1], state))
    if op == "&":
        return conj(*(_progress(a, state) for a in f[1:]))
    if op == "|":
        return disj(*(_progress(a, state) for a in f[1:]))
    if op == "X":
        return simplify(f[1])
    if op == "F":
        return disj(_progress(f[1], state), f)
    if op == "G":
        return conj(_progress(f[1], state), f)
    if op == "U":
        return disj(_progress(f[2], state), conj(_progress(f[1], state), f))
    raise LTLSyntaxError(f"unknown operator {op!r}")


@lru_cache(maxsize=None)
def simplify(f: Formula) -> Formula:
    """Canonical form of a formula (n-ary, sorted, constants absorbed) so that equal states
    hash equal. Progression only recombines subformulas of its input with &, | and !, so a
    simplified formula's progressions need no temporal rules of their own."""
    if isinstance(f, str) or len(f) == 1:
        return f
    op, args = f[0], [simplify(a) for a in f[1:]]
    if op == "&":
        return conj(*args)
    if op == "|":
        return disj(*args)
    if op == "!":
        return neg(args[0])
    return _temporal(op, *args)


def _temporal(op: str, *args: Formula) -> Formula:
    """X, F, G, U with the LTLf-valid constant and idempotence rules (X true stays: at the
    last state X true is false)."""
    if op in ("F", "G"):
        (g,) = args
        if g in (TRUE, FALSE):
            return g
        if isinstance(g, tuple) and g[0] == op:
            return g  # FF f = F f, GG f = G f
        if op == "G" and isinstance(g, tuple) and g[0] == "F":
            # On finite traces GF f and FG f both say "f at the last state"; FG is the one kept.
            return _temporal("F", _temporal("G", g[1]))
    elif op == "X" and args[0] == FALSE:
        return FALSE
    elif op == "U":
        left, right = args
        if right in (TRUE, FALSE):
            return right  # f U true = true; f U false = false
        if left == FALSE:
            return right
        if left == TRUE:
            return _temporal("F", right)
    return (op, *args)


_MAX_CLAUSES = 64  # past this a disjunctive form costs more than it saves


@lru_cache(maxsize=1 << 16)
def _normal(f: Formula) -> Formula:
    """A minimal disjunctive normal form over temporal subformulas and literals.

    Progression keeps recombining the same subformulas, e.g. A & ((A & (Y | B)) | B), which
    is A & (Y | B) again; without a normal form such states grow without end although the
    set of distinct progressions is finite. Clauses that contradict themselves or contain
    another clause are dropped.
    """
    clauses = _clauses(f)
    if clauses is None:
        return f
    minimal = [c for c in clauses if not any(d < c for d in clauses)]
    return disj(*(conj(*c) for c in minimal))


def _clauses(f: Formula) -> frozenset[frozenset[Formula]] | None:
    """f as a set of conjunctive clauses (None when there would be too many)."""
    if f == TRUE:
        return frozenset((frozenset(),))
    if f == FALSE:
        return frozenset()
    if isinstance(f, tuple) and f[0] == "!" and isinstance(f[1], tuple) and f[1][0] in "&|":
        dual = "|" if f[1][0] == "&" else "&"  # De Morgan
        return _clauses((dual, *(neg(a) for a in f[1][1:])))
    if isinstance(f, tuple) and f[0] == "|":
        parts = [_clauses(a) for a in f[1:]]
        if any(p is None for p in parts):
            return None
        out = frozenset().union(*parts)
    elif isinstance(f, tuple) and f[0] == "&":
        out = frozenset((frozenset(),))
        for a in f[1:]:
            part = _clauses(a)
            if part is None:
                return None
            out = frozenset(c | d for c in out for d in part
                            if not any(neg(x) in c for x in d))
            if len(out) > _MAX_CLAUSES:
                return None
    else:
        return frozenset((frozenset((f,)),))
    return out if len(out) <= _MAX_CLAUSES else None


def holds_at_end(f: Formula, state: Iterable[str]) -> bool:
    """Whether the one-state trace [state] satisfies f: the LTLf check at the trace's last state."""
    return _last(f, propositions(f) & frozenset(state))


@lru_cache(maxsize=1 << 20)
def _last(f: Formula, state: frozenset[str]) -> bool:
    if isinstance(f, str):
        return f in state
    op = f[0]
    if len(f) == 1:
        return f == TRUE
    if op == "!":
        return not _last(f[1], state)
    if op == "&":
        return all(_last(a, state) for a in f[1:])
    if op == "|":
        return any(_last(a, state) for a in f[1:])
    if op == "X":
        return False
    if op in ("F", "G"):
        return _last(f[1], state)
    return _last(f[2], state)  # U: the right side must hold now, nothing follows


def accepts(f: Formula, trace: Sequence[Iterable[str]]) -> bool:
    """Whether a finite, non-empty trace (a sequence of sets of true propositions) satisfies f."""
    if not trace:
        raise ValueError("a trace has at least one state")
    g = simplify(f)
    relevant = propositions(g)  # progression never adds propositions, so one set serves all
    for state in trace[:-1]:
        g = _step(g, relevant.intersection(state))
        if g == FALSE:
            return False
    return _last(g, relevant.intersection(trace[-1]))


# --------------------------------------------------------------------------- decoding grammar

OPERAND, UNARY_OP, BINARY_OP = "operand", "unary", "binary"


def token_kind(token: str) -> str:
    if token in UNARY:
        return UNARY_OP
    if token in BINARY:
        return BINARY_OP
    if token in CONSTANTS or is_proposition(token):
        return OPERAND
    raise LTLSyntaxError("unknown token", token)


def stack_depth(prefix: Sequence[str]) -> int:
    """How many complete operands a postfix prefix leaves on the stack (1: a whole formula)."""
    depth = 0
    for i, tok in enumerate(prefix):
        depth = push(depth, tok, i)
    return depth


def push(depth: int, token: str, position: int | None = None) -> int:
    """Stack depth after one more token; raises if the token has too few operands."""
    kind = token_kind(token)
    need = {OPERAND: 0, UNARY_OP: 1, BINARY_OP: 2}[kind]
    if depth < need:
        raise LTLSyntaxError(f"operator {token} needs {need} operand(s), has {depth}", token,
                             position)
    return depth + {OPERAND: 1, UNARY_OP: 0, BINARY_OP: -1}[kind]


def allowed_kinds(depth: int, remaining: int) -> frozenset[str]:
    """Token kinds that keep the sequence completable into one formula in `remaining` tokens.

    After a token the new depth d' must still be reducible to 1 by the tokens left, and each
    binary operator reduces depth by one, so d' - 1 <= remaining - 1.
    """
    if remaining < 1:
        return frozenset()
    kinds = set()
    if depth + 1 <= remaining:
        kinds.add(OPERAND)
    if depth >= 1 and depth <= remaining:
        kinds.add(UNARY_OP)
    if depth >= 2:
        kinds.add(BINARY_OP)
    return frozenset(kinds)


def next_tokens(prefix: Sequence[str], budget: int,
                operands: Iterable[str]) -> tuple[frozenset[str], bool]:
    """Tokens that may follow a postfix prefix within `budget` tokens in all, and whether the
    prefix is already one complete formula (so decoding may stop)."""
    depth = stack_depth(prefix)
    kinds = allowed_kinds(depth, budget - len(prefix))
    allowed: set[str] = set()
    if OPERAND in kinds:
        allowed.update(operands)
    if UNARY_OP in kinds:
        allowed.update(UNARY)
    if BINARY_OP in kinds:
        allowed.update(BINARY)
    return frozenset(allowed), depth == 1


# --------------------------------------------------------------------------- English read-back

def describe(f: Formula, names: Mapping[str, str] | None = None) -> str:
    """An English reading of a formula, for users to check what the parser understood."""
    names = names or {}
    def name(p: str) -> str:
        return names.get(p, p[len(PROPOSITION_PREFIX):].replace("_", " "))
    def say(g: Formula) -> str:
        if isinstance(g, str):
            return f"at {name(g)}"
        op = g[0]
        if len(g) == 1:
            return "always" if g == TRUE else "never"
        if op == "!":
            inner = g[1]
            if isinstance(inner, str):
                return f"not at {name(inner)}"
            return f"not ({say(inner)})"
        if op == "X":
            return f"next, {say(g[1])}"
        if op == "F":
            inner = g[1]
            if isinstance(inner, tuple) and inner[0] == "G" and isinstance(inner[1], str):
                return f"ending at {name(inner[1])}"  # F G p: p holds at the trace's end
            return f"eventually {say(g[1])}"
        if op == "G":
            inner = g[1]
            if isinstance(inner, tuple) and inner[0] == "!" and isinstance(inner[1], str):
                return f"never at {name(inner[1])}"
            return f"always {say(inner)}"
        if op == "U":
            return f"{say(g[1])} until {say(g[2])}"
        if op == "&":
            now = [say(a) for a in g[1:] if _is_literal(a)]
            later = [say(a) for a in g[1:] if not _is_literal(a)]
            if now and later:  # a & F b: at a now, b afterwards
                return f"{' and '.join(now)}, then {' and '.join(later)}"
            parts = now or later
            return (", and " if any(", then" in p for p in parts) else " and ").join(parts)
        return " or ".join(f"({say(a)})" if isinstance(a, tuple) and a[0] in "&|" else say(a)
                           for a in g[1:])
    return say(f)


def _is_literal(f: Formula) -> bool:
    """A proposition or a negated one: something that holds or not in the current state."""
    return isinstance(f, str) or (f[0] == "!" and isinstance(f[1], str))
