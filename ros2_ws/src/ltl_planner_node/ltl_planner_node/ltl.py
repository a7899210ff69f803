"""The LTL formula language: the one home of tokens, forms, progression and the decoding grammar.

Formulas are plain hashable values so that they can key caches and search states:
a proposition is a ``str`` (``"at_central_railway_station"``), ``TRUE``/``FALSE`` are 1-tuples,
and an operator node is a tuple ``(op, operand, ...)``. ``&`` and ``|`` are n-ary.

* ``parse_postfix`` builds the formula exactly as written (binary ``&``/``|``), so
  ``to_postfix(parse_postfix(s)) == s`` for every well-formed ``s``.
* ``progress`` implements the paper's Table I with simplification (true/false absorption,
  and/or flattening, sorted de-duplicated operands), so progressed formulas stay small and
  canonical; it is memoised.
* ``accepts`` is finite-trace (LTLf) acceptance: X is the strong next, F/U/M need their target
  within the trace, G/R/W must hold through the last state.
* ``parse_prefix`` reads the prefix notation of the Lang2LTL pattern set (``& F a F b``), its
  placeholders mapped to propositions by the caller.

Operators: ``!`` not, ``&`` and, ``|`` or, ``->`` implies, ``<->`` equivalent, ``X`` next,
``F`` eventually, ``G`` always, ``U`` until (strong), ``W`` weak until (a W b: a until b, or a
forever), ``R`` release (a R b: b holds up to and including the first a, or forever), ``M``
strong release (a R b, and a does come). ``->`` and ``<->`` are rewritten into ``!``, ``&``,
``|`` by ``simplify``; R, M and W have progression rules of their own.

Which semantics a task takes (``semantics``):

* FINITE (LTLf) for missions that end: the trace is the flight and ends where the drone lands.
  Visits, orders, avoidance, until, reactions whose obligations can all be met in a finite
  flight (``G (a -> X b)``) read this way; a plan is a path.
* INFINITE (LTL on infinite traces) for tasks that ask for something again and again: an
  eventuality (F, U, M) re-armed by an always (under G, the right side of R, the left side of
  W, in negation normal form). That is recurrence ``G F a``, patrols ``G F a & G F b``,
  ``G F (a & F b)``, and responses ``G (a -> F b)``. Under LTLf ``G F a`` would only mean "end
  at a", which turns a patrol of two places into an unsatisfiable task. A plan is a lasso: a
  prefix, then a cycle flown again and again. ``lasso_steps`` is progression for these tasks,
  one branch at a time, with the eventualities each branch postpones (a generalised Büchi
  automaton built lazily, state by state, from the formula's obligations).

A lasso whose cycle stays in one cell (``G (a -> F b)`` far from any a) is flown as a finite
mission ending there: for a formula without X, staying in a cell forever and ending the trace
there are the same.
"""
from __future__ import annotations

import re
from functools import lru_cache
from typing import Callable, Iterable, Iterator, Mapping, Sequence, Union

# Propositions are made from landmark names by the map's naming function (one home for it).
from osm_map_server.propositions import PROPOSITION_PREFIX, proposition, slug  # noqa: F401

Formula = Union[str, tuple]

CACHE_SIZE = 1 << 18
"""The most results each per-formula cache keeps: a parser node reads formulas it never saw
for as long as it runs, so an unbounded cache would grow with every instruction."""

TRUE: tuple = ("true",)
FALSE: tuple = ("false",)
UNARY = ("!", "X", "F", "G")
BINARY = ("&", "|", "->", "<->", "U", "W", "R", "M")
OPERATORS = UNARY + BINARY
FINITE, INFINITE = "finite", "infinite"
CONSTANTS = {"true": TRUE, "false": FALSE}
_PROPOSITION = re.compile(r"^at_[a-z0-9]+(?:_[a-z0-9]+)*$")
# Long computations (a progression's normal form, an automaton step) call a Check now and then;
# it may raise to abandon them (a planning deadline). Their caches keep only finished results.
Check = Callable[[], None]
CACHE_LIMIT = 1 << 18  # entries a step cache keeps before it starts afresh


def _no_check() -> None:
    """The default Check: never abandons a computation."""


def _remember(cache: dict, key, value):
    """Store a finished result in a bounded cache; returns the value."""
    if len(cache) >= CACHE_LIMIT:
        cache.clear()
    cache[key] = value
    return value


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

@lru_cache(maxsize=CACHE_SIZE)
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


_DUAL = {"F": "G", "G": "F", "U": "R", "R": "U", "M": "W", "W": "M"}


def neg(f: Formula) -> Formula:
    """Simplified negation: !true = false, !!f = f, and pushed through F and G by their
    duality (!F f = G !f, !G f = F !f), so that negation stacks such as ! F ! F ! f fold.
    It stops at U, R, M, W (their duals would bring operators the formula does not use, e.g.
    R into a parser's U-only vocabulary) and at X (on finite traces !X f holds at the end)."""
    if f == TRUE:
        return FALSE
    if f == FALSE:
        return TRUE
    if isinstance(f, tuple) and f[0] == "!":
        return f[1]
    if isinstance(f, tuple) and f[0] in ("F", "G"):
        return _temporal(_DUAL[f[0]], neg(f[1]))
    return ("!", f)


# --------------------------------------------------------------------------- postfix and infix

def tokenize(text: str | Sequence[str]) -> list[str]:
    return text.split() if isinstance(text, str) else list(text)


def parse_postfix(text: str | Sequence[str]) -> Formula:
    """Parse a postfix formula (operands first: 'a b F &' is a & F b), checking arity."""
    tokens = tokenize(text)
    if not tokens:
        raise LTLSyntaxError("empty formula")
    stack: tuple[Formula, ...] = ()
    for i, tok in enumerate(tokens):
        stack = stack_after(stack, tok, i)
    if len(stack) != 1:
        raise LTLSyntaxError(f"{len(stack)} operands left over: the formula is not one expression "
                             f"(an operator is missing)")
    return stack[0]


def stack_after(stack: tuple[Formula, ...], token: str, position: int | None = None
                ) -> tuple[Formula, ...]:
    """The operand stack of a postfix reading after one more token (the formulas as written);
    a decoder keeps it per prefix to see the subformulas an operator would combine."""
    if token in CONSTANTS:
        return stack + (CONSTANTS[token],)
    if is_proposition(token):
        return stack + (token,)
    if token in UNARY:
        if not stack:
            raise LTLSyntaxError(f"operator {token} is missing its operand", token, position)
        return stack[:-1] + ((token, stack[-1]),)
    if token in BINARY:
        if len(stack) < 2:
            raise LTLSyntaxError(f"operator {token} needs two operands, has {len(stack)}", token,
                                 position)
        return stack[:-2] + ((token, stack[-2], stack[-1]),)
    raise LTLSyntaxError("unknown token (expected an operator, true, false or at_<name>)",
                         token, position)


# The Lang2LTL prefix notation's operator tokens: i implies, e equivalent, M strong release.
PREFIX_OPERATORS = {"!": "!", "X": "X", "F": "F", "G": "G", "&": "&", "|": "|", "i": "->",
                    "e": "<->", "U": "U", "W": "W", "R": "R", "M": "M"}


def parse_prefix(text: str | Sequence[str], placeholders: Mapping[str, Formula]) -> Formula:
    """Parse a formula in the prefix notation of the Lang2LTL pattern set (``& F a F b``).

    Operands are placeholders (``a``, ``b``, ...) that `placeholders` maps to formulas (usually
    propositions), propositions (``at_<name>``) or ``true``/``false``; operators are ``!``,
    ``X``, ``F``, ``G``, ``&``, ``|``, ``i`` (implies), ``e`` (equivalent), ``U``, ``W``,
    ``R`` and ``M``, each before its operands. Arity is checked like ``parse_postfix``'s."""
    tokens = tokenize(text)
    if not tokens:
        raise LTLSyntaxError("empty formula")
    stack: list[Formula] = []
    for i in range(len(tokens) - 1, -1, -1):  # right to left: operands come before operators
        tok = tokens[i]
        op = PREFIX_OPERATORS.get(tok)
        if op is None:
            stack.append(_prefix_operand(tok, i, placeholders))
        elif op in UNARY:
            if not stack:
                raise LTLSyntaxError(f"operator {tok} is missing its operand", tok, i)
            stack.append((op, stack.pop()))
        else:
            if len(stack) < 2:
                raise LTLSyntaxError(f"operator {tok} needs two operands, has {len(stack)}", tok, i)
            left = stack.pop()
            stack.append((op, left, stack.pop()))
    if len(stack) != 1:
        raise LTLSyntaxError(f"{len(stack)} operands left over: the formula is not one expression "
                             f"(an operator is missing)")
    return stack[0]


def _prefix_operand(token: str, position: int, placeholders: Mapping[str, Formula]) -> Formula:
    if token in placeholders:
        return placeholders[token]
    if token in CONSTANTS:
        return CONSTANTS[token]
    if is_proposition(token):
        return token
    known = ", ".join(sorted(placeholders)) or "none"
    raise LTLSyntaxError(f"unknown token (not an operator, and no proposition given for this "
                         f"placeholder; placeholders: {known})", token, position)


def _leaf_text(f: Formula) -> str | None:
    """How both written forms spell a leaf: a proposition as itself, a constant by its name;
    None for an operator node."""
    if isinstance(f, str):
        return f
    return f[0] if len(f) == 1 else None


def to_postfix(f: Formula) -> str:
    """Postfix string; n-ary & and | are written as a left fold of binary operators."""
    leaf = _leaf_text(f)
    if leaf is not None:
        return leaf
    op = f[0]
    if op in UNARY:
        return f"{to_postfix(f[1])} {op}"
    parts = [to_postfix(a) for a in f[1:]]
    out = f"{parts[0]} {parts[1]} {op}"
    for p in parts[2:]:
        out = f"{out} {p} {op}"
    return out


def to_infix(f: Formula) -> str:
    """Readable infix: '(at_a & F (at_b & F at_c)) & G !at_d'."""
    leaf = _leaf_text(f)
    if leaf is not None:
        return leaf
    op = f[0]
    if op in UNARY:
        return f"!{_wrapped(f[1])}" if op == "!" else f"{op} {_wrapped(f[1])}"
    return f" {op} ".join(_wrapped(a) for a in f[1:])


def _wrapped(f: Formula) -> str:
    """Infix of an operand, in parentheses when it is itself a binary expression."""
    s = to_infix(f)
    return f"({s})" if isinstance(f, tuple) and f[0] in BINARY else s


@lru_cache(maxsize=CACHE_SIZE)
def propositions(f: Formula) -> frozenset[str]:
    if isinstance(f, str):
        return frozenset((f,))
    return frozenset().union(*(propositions(a) for a in f[1:])) if len(f) > 1 else frozenset()


# --------------------------------------------------------------------------- semantics

def progress(f: Formula, state: Iterable[str], check: Check | None = None) -> Formula:
    """The formula that the rest of the trace must satisfy after a state (Table I).

    `check` is called now and then while the step's normal form is built; it may raise to
    abandon the step (a planning deadline). Raises ProgressionTooLarge past the size limits."""
    g = simplify(f)
    return _step(g, propositions(g) & frozenset(state), check or _no_check)


_PROGRESSIONS: dict[tuple[Formula, frozenset[str]], Formula] = {}


def _step(f: Formula, state: frozenset[str], check: Check) -> Formula:
    """One progression step, in the Boolean normal form that keeps progressions finite (cached).
    Raises ProgressionTooLarge, caching nothing, when the step's result is past the limits."""
    key = (f, state)
    found = _PROGRESSIONS.get(key)
    if found is None:
        found = _normal(_progress(f, state), check)
        if too_large(found):
            raise ProgressionTooLarge(f)
        _remember(_PROGRESSIONS, key, found)
    return found


MAX_PROGRESSION_SIZE = 20_000
MAX_PROGRESSION_DEPTH = 100
"""Limits on a progressed formula (operators and operands; levels of nesting). `_normal` keeps
progressions small, but past MAX_CLAUSES it gives up and a step returns the formula as it
stands; the next step then rebuilds that formula's whole Boolean skeleton and adds to it, so a
task whose normal form keeps giving up (many disjunctions side by side, one of them an until)
gains levels at every state of a long trace, without end. A decoded candidate did so inside
`accepts` and stalled a training run. The planner plans within the same limits."""


class ProgressionTooLarge(ValueError):
    """A progression of a formula grew past MAX_PROGRESSION_SIZE or MAX_PROGRESSION_DEPTH: the
    formula cannot be checked on (or planned for) that trace. Rewards count it as rejected."""

    def __init__(self, progressed: Formula):
        super().__init__(
            f"a progression of the formula grows past {MAX_PROGRESSION_SIZE} operators and "
            f"operands or {MAX_PROGRESSION_DEPTH} levels of nesting (the LTL normal form keeps "
            f"at most {MAX_CLAUSES} clauses)")
        self.progressed = progressed  # the formula of the step that went past them


def _nodes(f: Formula) -> Iterator[tuple[Formula, int]]:
    """Every node of a formula with its level (1 for the root), iteratively: safe at any depth."""
    stack = [(f, 1)]
    while stack:
        g, level = stack.pop()
        yield g, level
        if isinstance(g, tuple):
            stack.extend((a, level + 1) for a in g[1:])


def formula_size(f: Formula) -> int:
    """Operators and operands in a formula."""
    return sum(1 for _ in _nodes(f))


def formula_depth(f: Formula) -> int:
    """Nesting depth of a formula: 1 for a proposition."""
    return max(level for _, level in _nodes(f))


def too_large(f: Formula) -> bool:
    """Whether f is past MAX_PROGRESSION_SIZE or MAX_PROGRESSION_DEPTH; it walks at most
    MAX_PROGRESSION_SIZE + 1 nodes, so it stays cheap on a formula of any size."""
    return any(i >= MAX_PROGRESSION_SIZE or level > MAX_PROGRESSION_DEPTH
               for i, (_, level) in enumerate(_nodes(f)))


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
    if op in ("U", "W"):
        return disj(_progress(f[2], state), conj(_progress(f[1], state), f))
    if op in ("R", "M"):  # they differ only at the end: M needs its a, R does not
        return conj(_progress(f[2], state), disj(_progress(f[1], state), f))
    raise LTLSyntaxError(f"unknown operator {op!r}: progress() takes simplified formulas")


@lru_cache(maxsize=CACHE_SIZE)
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
    if op == "->":
        return disj(neg(args[0]), args[1])
    if op == "<->":
        return disj(conj(*args), conj(*(neg(a) for a in args)))
    return _temporal(op, *args)


def _temporal(op: str, *args: Formula, finite: bool = True) -> Formula:
    """A temporal node with the constant and idempotence rules valid for the semantics: on
    finite traces X true stays (at the last state it is false) and G F f becomes F G f; on
    infinite traces X true is true and G F f stays a recurrence."""
    if op in ("F", "G"):
        (g,) = args
        if g in (TRUE, FALSE):
            return g
        if isinstance(g, tuple) and g[0] == op:
            return g  # FF f = F f, GG f = G f
        if finite and op == "G" and isinstance(g, tuple) and g[0] == "F":
            # On finite traces GF f and FG f both say "f at the last state"; FG is the one kept.
            return _temporal("F", _temporal("G", g[1]))
        return (op, g)
    if op == "X":
        (g,) = args
        return g if g == FALSE or (g == TRUE and not finite) else (op, g)
    if op not in ("U", "W", "R", "M"):
        raise LTLSyntaxError(f"unknown operator {op!r}")
    # a U b: a until b comes; a W b: the same, or a forever. R and M are their duals
    # (a R b = !(!a U !b), a M b = !(!a W !b)): one set of rules, true and false, F and G swapped.
    left, right = args
    top, bottom, reach, stay = ((TRUE, FALSE, "F", "G") if op in ("U", "W")
                                else (FALSE, TRUE, "G", "F"))
    first_kind = op in ("U", "R")
    if right == top or left == right:
        return right
    if right == bottom:
        return bottom if first_kind else _temporal(stay, left, finite=finite)
    if left == bottom:
        return right
    if left == top:
        return _temporal(reach, right, finite=finite) if first_kind else top
    family = ("U", "W") if op in ("U", "W") else ("R", "M")
    if isinstance(left, tuple) and left[0] in family and left[2] == right:
        # (a U b) U b = a U b: the inner until already waits for the same b; the outer one is
        # strong if either is (W, and the duals R and M, alike; on finite and infinite traces)
        kind = family[0] if family[0] in (op, left[0]) else family[1]
        return _temporal(kind, left[1], right, finite=finite)
    return (op, left, right)


MAX_CLAUSES = 64  # past this a disjunctive form costs more than it saves


def _normal(f: Formula, check: Check) -> Formula:
    """A minimal disjunctive normal form over temporal subformulas and literals.

    Progression keeps recombining the same subformulas, e.g. A & ((A & (Y | B)) | B), which
    is A & (Y | B) again; without a normal form such states grow without end although the
    set of distinct progressions is finite. Clauses that contradict themselves or contain
    another clause are dropped.
    """
    clauses = _clauses(f, check)
    if clauses is None:
        return f
    minimal = [c for c in clauses if not any(d < c for d in clauses)]
    return disj(*(conj(*c) for c in minimal))


def _clauses(f: Formula, check: Check) -> frozenset[frozenset[Formula]] | None:
    """f as a set of conjunctive clauses (None when there would be too many)."""
    if f == TRUE:
        return frozenset((frozenset(),))
    if f == FALSE:
        return frozenset()
    if isinstance(f, tuple) and f[0] == "!" and isinstance(f[1], tuple) and f[1][0] in "&|":
        dual = "|" if f[1][0] == "&" else "&"  # De Morgan
        return _clauses((dual, *(neg(a) for a in f[1][1:])), check)
    if isinstance(f, tuple) and f[0] == "|":
        parts = [_clauses(a, check) for a in f[1:]]
        if any(p is None for p in parts):
            return None
        out = frozenset().union(*parts)
    elif isinstance(f, tuple) and f[0] == "&":
        out = frozenset((frozenset(),))
        for a in f[1:]:
            part = _clauses(a, check)
            check()
            if part is None:
                return None
            out = frozenset(c | d for c in out for d in part
                            if not any(neg(x) in c for x in d))
            if len(out) > MAX_CLAUSES:
                return None
    else:
        return frozenset((frozenset((f,)),))
    return out if len(out) <= MAX_CLAUSES else None


def holds_at_end(f: Formula, state: Iterable[str]) -> bool:
    """Whether the one-state trace [state] satisfies f: the LTLf check at the trace's last state."""
    g = simplify(f)
    return _last(g, propositions(g) & frozenset(state))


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
    if op in ("U", "R"):  # U: its target now, nothing follows; R: b now, nothing to release
        return _last(f[2], state)
    if op == "W":
        return _last(f[1], state) or _last(f[2], state)
    if op == "M":
        return _last(f[1], state) and _last(f[2], state)
    raise LTLSyntaxError(f"unknown operator {op!r}: holds_at_end() simplifies first")


def accepts(f: Formula, trace: Sequence[Iterable[str]]) -> bool:
    """Whether a finite, non-empty trace (a sequence of sets of true propositions) satisfies f.
    Raises ProgressionTooLarge when f's progression along the trace grows past the limits."""
    if not trace:
        raise ValueError("a trace has at least one state")
    g = simplify(f)
    relevant = propositions(g)  # progression never adds propositions, so one set serves all
    for state in trace[:-1]:
        g = _step(g, relevant.intersection(state), _no_check)
        if g == FALSE:
            return False
    return _last(g, relevant.intersection(trace[-1]))


def is_run(f: Formula, trace: Sequence[Iterable[str]],
           cycle: Sequence[Iterable[str]] | None = None) -> bool:
    """Whether a flight is a run of the task f in the semantics the planner gives f
    (`semantics`): a flight that ends (``trace`` alone) under LTLf, and never for an INFINITE
    task, since no flight that ends patrols (under LTLf ``G F a`` would only mean "end at a",
    so every "go to a" flight would reward the patrol reading); a lasso (``trace`` then
    ``cycle`` again and again) under infinite-trace LTL (`accepts_lasso`). Rewards and dev
    scores that judge a formula by trajectories call this; `accepts` stays plain LTLf. Models
    trained or selected before this rule (main 9ba6a90 and earlier) scored a recurrence on a
    finite trajectory by LTLf. Raises ProgressionTooLarge as `accepts` does; a reward counts
    such a formula as no run."""
    if cycle is not None:
        return accepts_lasso(f, trace, cycle)
    return semantics(f) == FINITE and accepts(f, trace)


# --------------------------------------------------------------------------- infinite traces

def semantics(f: Formula) -> str:
    """INFINITE for a task that asks for something again and again (an eventuality re-armed by
    an always, in negation normal form: G F a, G (a -> F b), G F (a & F b)); FINITE (LTLf)
    for every other task. See the module docstring."""
    return INFINITE if recurring(nnf(f)) else FINITE


def recurring(f: Formula) -> tuple[Formula, ...]:
    """The eventualities (F, U) of an NNF formula that an always re-arms: those in the scope of
    a G or of the right side of an R, in canonical order. A lasso's cycle must meet each of
    them again and again; any other eventuality can be pending at no state of an accepting
    cycle (nothing would bring it back once met), so it never needs a lap to meet it."""
    found: set[Formula] = set()
    stack = [(f, False)]
    while stack:
        g, always = stack.pop()
        if isinstance(g, str) or len(g) == 1:
            continue
        op = g[0]
        if op in ("F", "U") and always:
            found.add(g)
        if op == "G":
            stack.append((g[1], True))
        elif op == "R":
            stack += [(g[1], always), (g[2], True)]
        else:
            stack.extend((a, always) for a in g[1:])
    return tuple(sorted(found, key=_order_key))


@lru_cache(maxsize=1 << 16)
def nnf(f: Formula, negated: bool = False) -> Formula:
    """The negation normal form under infinite-trace semantics: negations on propositions only;
    operators !, &, |, X, F, G, U and R (-> and <-> rewritten, a M b = b U (a & b),
    a W b = b R (a | b)); constants folded, X self-dual (!X f = X !f on infinite traces)."""
    if isinstance(f, str):
        return ("!", f) if negated else f
    op = f[0]
    if len(f) == 1:
        return neg(f) if negated else f
    if op == "!":
        return nnf(f[1], not negated)
    if op == "->":
        return nnf(("|", ("!", f[1]), f[2]), negated)
    if op == "<->":
        return nnf(("|", ("&", f[1], f[2]), ("&", ("!", f[1]), ("!", f[2]))), negated)
    if op == "M":
        return nnf(("U", f[2], ("&", f[1], f[2])), negated)
    if op == "W":
        return nnf(("R", f[2], ("|", f[1], f[2])), negated)
    args = [nnf(a, negated) for a in f[1:]]
    if op in ("&", "|"):
        return (disj if (op == "&") == negated else conj)(*args)
    if op == "X":
        return _temporal("X", *args, finite=False)
    return _temporal(_DUAL[op] if negated else op, *args, finite=False)


def eventualities(f: Formula) -> tuple[Formula, ...]:
    """The F and U subformulas of an NNF formula, in canonical order: the acceptance
    conditions of its lassos (each must be met, not postponed, somewhere in the cycle)."""
    found: set[Formula] = set()
    stack = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, tuple) and len(g) > 1:
            if g[0] in ("F", "U"):
                found.add(g)
            stack.extend(g[1:])
    return tuple(sorted(found, key=_order_key))


Obligations = frozenset  # NNF formulas that must hold from the current state on
Branch = tuple[Obligations, frozenset[Formula]]  # (obligations from the next state on, postponed)
MET: tuple[Branch, ...] = ((frozenset(), frozenset()),)  # nothing asked of the future
_STEPS: dict[tuple[Obligations, frozenset[str]], tuple[Branch, ...]] = {}
_WAYS: dict[tuple[Formula, frozenset[str]], tuple[Branch, ...]] = {}


def lasso_steps(obligations: Obligations, state: frozenset[str],
                check: Check = _no_check) -> tuple[Branch, ...]:
    """Infinite-trace progression of a set of NNF obligations through one state, one branch per
    way of meeting them: (obligations from the next state on, the eventualities postponed).

    A branch decides every disjunction: F f holds now through f or is postponed to the next
    state, a U b through b or through a and itself next, a R b through a and b or through b and
    itself next. A lasso satisfies the task iff some branch sequence around its cycle postpones
    no eventuality forever (a generalised Büchi condition, as in tableau translations of LTL to
    automata, here built lazily from the obligations met). Two reductions keep the branches
    few, as LTL-to-Büchi translators do: obligations implied by another of the same set are
    dropped (f beside G f, b beside a R b, F f or a U f beside f), and a branch is dropped when
    another asks no more of the future and postpones no more (subsumption). Subsumption is
    applied as the branches are built, obligation by obligation (a branch subsumed by one
    part's stays subsumed whatever the other parts add), so their number stays near the
    answer's instead of the product of every obligation's choices.

    `check` is called now and then while a step is built; it may raise to abandon the step
    (a planning deadline): nothing half-built is cached. Results are cached."""
    key = (obligations, state)
    found = _STEPS.get(key)
    if found is None:
        branches = _conjunction([_ways(f, state, check) for f in obligations], check)
        branches = _minimal([(_reduced(following), postponed)
                             for following, postponed in branches], check)
        found = _remember(_STEPS, key, tuple(sorted(branches, key=_branch_order)))
    return found


def _branch_order(branch: Branch) -> tuple:
    following, postponed = branch
    return (len(following), len(postponed), sorted(map(_order_key, following)),
            sorted(map(_order_key, postponed)))


def _reduced(obligations: Obligations) -> Obligations:
    """The obligations without those another of them implies."""
    implied = set()
    for f in obligations:
        if isinstance(f, tuple) and f[0] in ("G", "R"):
            implied.add(f[-1])  # G f and a R f both hold f now
    for f in obligations:
        if isinstance(f, tuple) and f[0] in ("F", "U") and f[-1] in obligations:
            implied.add(f)  # its target holds now
    return obligations - implied if implied & obligations else obligations


def _ways(f: Formula, state: frozenset[str], check: Check) -> tuple[Branch, ...]:
    """The minimal branches that meet the NNF obligation f in a state (cached per formula and
    the state's propositions that f mentions)."""
    state = state & propositions(f)
    key = (f, state)
    found = _WAYS.get(key)
    if found is None:
        found = _remember(_WAYS, key, _minimal(_expand(f, state, check), check))
    return found


def _expand(f: Formula, state: frozenset[str], check: Check) -> Sequence[Branch]:
    if isinstance(f, str):
        return MET if f in state else ()
    op = f[0]
    if len(f) == 1:
        return MET if f == TRUE else ()
    if op == "!":
        return () if f[1] in state else MET
    if op == "&":
        return _conjunction([_ways(a, state, check) for a in f[1:]], check)
    if op == "|":
        return [way for a in f[1:] for way in _ways(a, state, check)]
    if op == "X":
        following = frozenset(c for c in _conjuncts(f[1]) if c != TRUE)
        return () if FALSE in following or _contradicts(following) else ((following, frozenset()),)
    if op == "G":
        return _product(_ways(f[1], state, check), _carried(f, False), check)
    if op == "F":
        return [*_ways(f[1], state, check), *_carried(f, True)]
    if op == "U":  # a U b: b now, or a now and the until again
        return [*_ways(f[2], state, check),
                *_product(_ways(f[1], state, check), _carried(f, True), check)]
    if op == "R":  # a R b: a and b now (released), or b now and the release again
        right = _ways(f[2], state, check)
        return [*_product(_ways(f[1], state, check), right, check),
                *_product(right, _carried(f, False), check)]
    raise LTLSyntaxError(f"unknown operator {op!r}: lasso_steps() takes NNF obligations")


def _carried(f: Formula, postponed: bool) -> tuple[Branch, ...]:
    """The one branch that carries f to the next state (postponing it, for an eventuality)."""
    itself = frozenset((f,))
    return ((itself, itself if postponed else frozenset()),)


def _conjunction(parts: list[tuple[Branch, ...]], check: Check) -> tuple[Branch, ...]:
    """The minimal branches meeting every part, the parts with fewest branches first (so that a
    part with none ends it before anything is built)."""
    branches = MET
    for part in sorted(parts, key=len):
        branches = _minimal(_product(branches, part, check), check)
        if not branches:
            break
    return branches


def _product(left: Sequence[Branch], right: Sequence[Branch], check: Check) -> Sequence[Branch]:
    """Every consistent pairing of a left and a right branch: both parts met."""
    if left is MET:
        return right
    if right is MET:
        return left
    out = []
    for following, postponed in left:
        check()
        for more, later in right:
            both = following | more
            if not (following and more and _contradicts(both)):
                out.append((both, postponed | later))
    return out


def _minimal(branches: Sequence[Branch], check: Check) -> tuple[Branch, ...]:
    """The branches that no other subsumes (asks no more of the future, postpones no more)."""
    unique = set(branches)
    if len(unique) <= 1:
        return tuple(unique)
    kept: list[Branch] = []
    for following, postponed in sorted(unique, key=lambda b: len(b[0]) + len(b[1])):
        check()
        if not any(f <= following and p <= postponed for f, p in kept):
            kept.append((following, postponed))
    return tuple(kept)


def _contradicts(obligations: Obligations) -> bool:
    """Whether a set of obligations holds a proposition and its negation."""
    return any(isinstance(c, str) and ("!", c) in obligations for c in obligations)


def acceptance_step(counter: int, postponed: frozenset[Formula],
                    goals: Sequence[Formula]) -> tuple[int, bool]:
    """Degeneralised Büchi bookkeeping for a lasso search: the counter names the next
    eventuality of `goals` to see met (not postponed); a step moves it past every goal it
    meets in turn, and is accepting when the counter wraps (every goal met since the last wrap).
    A cycle through an accepting step meets every goal, again and again."""
    while counter < len(goals) and goals[counter] not in postponed:
        counter += 1
    return (0, True) if counter == len(goals) else (counter, False)


def accepts_lasso(f: Formula, prefix: Sequence[Iterable[str]],
                  cycle: Sequence[Iterable[str]]) -> bool:
    """Whether the infinite trace prefix + cycle + cycle + ... satisfies f (infinite-trace LTL),
    by the automaton of ``lasso_steps`` run over the lasso's positions."""
    if not cycle:
        raise ValueError("a lasso's cycle has at least one state")
    task = nnf(f)
    goals = eventualities(task)
    relevant = propositions(task)
    labels = [relevant.intersection(s) for s in [*prefix, *cycle]]
    loop = len(prefix)
    def successors(node):
        position, obligations, counter = node
        after = position + 1 if position + 1 < len(labels) else loop
        for following, postponed in lasso_steps(obligations, labels[position]):
            nxt, accepting = acceptance_step(counter, postponed, goals)
            yield (after, following, nxt), accepting
    first = (0, frozenset((task,)), 0)
    reached, frontier, accepting_edges = {first}, [first], []
    while frontier:
        node = frontier.pop()
        for target, accepting in successors(node):
            if accepting:
                accepting_edges.append((node, target))
            if target not in reached:
                reached.add(target)
                frontier.append(target)
    return any(_reaches(target, source, successors) for source, target in accepting_edges)


def _reaches(source, target, successors) -> bool:
    seen, frontier = {source}, [source]
    while frontier:
        node = frontier.pop()
        if node == target:
            return True
        for nxt, _ in successors(node):
            if nxt not in seen:
                seen.add(nxt)
                frontier.append(nxt)
    return False


# --------------------------------------------------------------------------- decoding grammar

OPERAND, UNARY_OP, BINARY_OP = "operand", "unary", "binary"
DEPTH_CHANGE = {OPERAND: 1, UNARY_OP: 0, BINARY_OP: -1}
"""How a token of each kind changes the operand stack of a postfix prefix (one formula: 1)."""


def token_kind(token: str) -> str:
    if token in UNARY:
        return UNARY_OP
    if token in BINARY:
        return BINARY_OP
    if token in CONSTANTS or is_proposition(token):
        return OPERAND
    raise LTLSyntaxError("unknown token", token)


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


@lru_cache(maxsize=1 << 16)
def implies(f: Formula, g: Formula) -> bool:
    """Whether f entails g by their syntax alone, on finite and on infinite traces: sound, not
    complete (False means not shown). What holds now holds eventually, G h holds h now, F, G,
    X and U are monotone, FF = F and GG = G."""
    if f == g or g == TRUE or f == FALSE:
        return True
    fop = f[0] if isinstance(f, tuple) else None
    gop = g[0] if isinstance(g, tuple) else None
    if gop == "&":
        return all(implies(f, h) for h in g[1:])
    if fop == "|":
        return all(implies(h, g) for h in f[1:])
    return bool(
        (fop == "&" and any(implies(h, g) for h in f[1:]))
        or (gop == "|" and any(implies(f, h) for h in g[1:]))
        or (fop == "G" and implies(f[1], g))
        or (gop in ("F", "U") and implies(f, g[-1]))
        or (fop == "F" and gop == "F" and implies(f[1], g))
        or (fop == "F" and isinstance(f[1], tuple) and f[1][0] == "|"  # F (a | b) = F a | F b
            and all(implies(("F", h), g) for h in f[1][1:]))
        or (fop == "U" and gop == "F" and implies(f[2], g))
        or (fop == "G" and gop == "G" and implies(f, g[1]))
        or (fop == gop == "X" and implies(f[1], g[1]))
        or (fop == gop == "U" and implies(f[1], g[1]) and implies(f[2], g[2]))
        or (fop == gop == "!" and implies(g[1], f[1])))


@lru_cache(maxsize=1 << 16)
def redundant(op: str, *operands: Formula) -> bool:
    """Whether the node `op operands` says no more than one of its operands, or is a constant:
    a & b or a | b where one entails the other, a U b where a entails b (then it is b), F f
    where f entails F f (F (F a | F b)), G f where G f is entailed by f, and any node
    `simplify` folds into an operand, into true or false, or (!!f) into f. A decoder never needs
    such a node: the operand alone says the same in fewer tokens."""
    if op in ("&", "|") and (implies(*operands) or implies(*reversed(operands))):
        return True
    if (op == "U" and implies(*operands)) or (op == "F" and implies((op, *operands), *operands)) \
            or (op == "G" and implies(*operands, (op, *operands))):
        return True
    kept = [simplify(f) for f in operands]  # a list: hashing nested tuples costs, == stops early
    kept += [f[1] for f in kept if isinstance(f, tuple) and f[0] == "!"]
    return simplify((op, *operands)) in (*kept, TRUE, FALSE)


# --------------------------------------------------------------------------- English read-back

Phrasing = Callable[[Formula, Callable[[str], str]], "str | None"]
"""A reader of whole tasks: a formula and a proposition's display name give the task's reading
when the reader knows the task (the parser's mission patterns: `patterns.phrase`), else None."""


def describe(f: Formula, names: Mapping[str, str] | None = None,
             phrase: Phrasing | None = None) -> str:
    """An English reading of a formula, for users to check what the parser understood.

    A task reads as its parts: where the flight starts (a proposition at the top: "from A"),
    what to do, and what to keep away from, the whole way ("never at X") or until a place is
    reached ("keep out of X until ..."). `phrase` reads the parts it knows (the mission patterns
    live in the parser package, which this one must not import); the rest is read operator by
    operator. Recurrences read as patrols ("patrol Ateneum and Kinopalatsi"); how many laps are
    flown is the bridge's `patrol_laps`, which a reading of the formula cannot know."""
    return _Reader(names or {}, phrase).task(f)


_SEVERAL = ("|", "U", "W", "R", "M")  # operators whose reading has two parts joined by a word


class _Reader:
    """describe's reading of one formula: a task, its parts, then operator by operator."""

    def __init__(self, names: Mapping[str, str], phrase: Phrasing | None):
        self.names, self.phrase = names, phrase

    def name(self, p: str) -> str:
        return self.names.get(p, p[len(PROPOSITION_PREFIX):].replace("_", " "))

    def known(self, parts: Sequence[Formula]) -> str | None:
        """The phrasing's reading of the conjunction of parts, when it knows it."""
        return self.phrase(_conj_as_written(parts), self.name) if self.phrase and parts else None

    def task(self, f: Formula) -> str:
        """A whole task: as the phrasing knows it, else its parts (a start is a part too)."""
        parts = _conjuncts(f)
        known = self.known(parts)
        if known is not None:
            return known
        return self.composition(parts) if len(parts) > 1 or _is_literal(f) else self.say(f)

    def composition(self, parts: Sequence[Formula]) -> str:
        """The start, the task, then the constraints. An avoid-until beside a task (the
        grammar's "..., keeping away from X until A") is a constraint unless the phrasing
        reads it as part of the task (the ordered visits are made of such untils)."""
        starts = [p for p in parts if _is_literal(p)]
        never = [p for p in parts if _is_never(p)]
        rest = [p for p in parts if p not in starts and p not in never]
        keep_out = ([p for p in rest if _is_keep_out(p)]
                    if len(rest) > 1 and self.known(rest) is None else [])
        task = [p for p in rest if p not in keep_out]
        said = ([self.tasks(task)] if task else []) + ([self.tasks(never)] if never else [])
        said += [self.task(p) for p in keep_out]
        if not starts:
            return ", and ".join(said)
        return (f"{self.start(starts, False)}, {', and '.join(said)}" if said
                else self.start(starts, True))

    def start(self, literals: Sequence[Formula], alone: bool) -> str:
        """Where the flight starts: "from A" before the task, "start at A" alone."""
        if all(isinstance(p, str) for p in literals):
            places = english_list([self.name(p) for p in literals])
            return f"start at {places}" if alone else f"from {places}"
        return "start " + " and ".join(self.say(p) for p in literals)

    def tasks(self, parts: Sequence[Formula]) -> str:
        """Parts read together: as one when the phrasing knows them, recurrences as one patrol,
        every other part on its own."""
        known = self.known(parts)
        if known is not None:
            return known
        patrols = [p for p in parts if _patrol(p) is not None]
        said = [self.patrol(patrols)] if patrols else []
        return _joined(said + [self.known([p]) or self.say(p) for p in parts if p not in patrols])

    def say(self, g: Formula, nested: bool = False) -> str:
        """Operator by operator. nested: under a temporal operator, where an always holds
        "from then on" and not from the start."""
        if isinstance(g, str):
            return f"at {self.name(g)}"
        op = g[0]
        if len(g) == 1:
            return "always" if g == TRUE else "never"
        if op == "!":
            inner = g[1]
            if isinstance(inner, str):
                return f"not at {self.name(inner)}"
            return f"not ({self.say(inner, nested)})"
        if op == "X":
            return f"next, {self.operand(g[1])}"
        if op == "F":
            inner = g[1]
            if isinstance(inner, tuple) and inner[0] == "G":
                if isinstance(inner[1], str):
                    return f"ending at {self.name(inner[1])}"  # F G p: p at the trace's end
                return f"from some point on, {self.always(inner, False)}"
            return f"eventually {self.operand(inner)}"
        if op == "G":
            return self.always(g, nested)
        if op == "->":
            return f"if {self.part(g[1], nested)}, then {self.part(g[2], nested)}"
        if op == "<->":
            return f"{self.part(g[1], nested)} exactly when {self.part(g[2], nested)}"
        if op == "U":
            return self.until(g[1], g[2])
        if op == "W":
            return f"{self.until(g[1], g[2])}, or always"
        if op in ("R", "M"):
            return (f"{self.part(g[2], True)} up to and including {self.part(g[1], True)}"
                    + (", or always" if op == "R" else ""))
        if op == "&":
            return self.conjunction(g, nested)
        return " or ".join(self.part(a, nested, ("&", "|")) for a in g[1:])

    def always(self, g: Formula, nested: bool) -> str:
        """G f: a patrol; never at X; whenever a trigger holds, what follows (G (a -> f) and
        G (!a | f), the form simplify writes); else always f."""
        inner = g[1]
        then = " from then on" if nested else ""
        if _patrol(g) is not None:
            return self.patrol([g])
        if _is_not_at(inner):
            return f"never at {self.name(inner[1])}{then}"
        trigger = _trigger(inner)
        if trigger is not None:
            when, what = trigger
            return (f"whenever {' and '.join(self.say(w, True) for w in when)}, "
                    + " or ".join(self.say(w, True) for w in what))
        return f"always {self.operand(inner)}{then}"

    def until(self, a: Formula, b: Formula) -> str:
        """a U b: "stay at A" or "keep out of A" until b."""
        until = f"until {self.part(b, True)}"
        if isinstance(a, str):
            return f"stay at {self.name(a)} {until}"
        if _is_not_at(a):
            return f"keep out of {self.name(a[1])} {until}"
        return f"{self.part(a, True)} {until}"

    def conjunction(self, g: Formula, nested: bool) -> str:
        patrols = [c for c in _conjuncts(g) if _patrol(c) is not None]
        if patrols:
            rest = [c for c in _conjuncts(g) if _patrol(c) is None]
            return ", and ".join([self.patrol(patrols)]
                                 + ([self.say(_conj_as_written(rest), nested)] if rest else []))
        now = [self.say(a, nested) for a in g[1:] if _is_literal(a)]
        later = [self.say(a, nested) for a in g[1:] if not _is_literal(a)]
        if now and later:  # a & F b: at a now, b afterwards
            return f"{' and '.join(now)}, then {' and '.join(later)}"
        return _joined(now or later)

    def operand(self, g: Formula) -> str:
        """The operand of X, F or G: "eventually (at A or at B)", but "eventually at A, then
        at B" (a conjunction reads as a step and what follows)."""
        return self.part(g, True, _SEVERAL)

    def part(self, g: Formula, nested: bool, bracketed: Sequence[str] = ("&", *_SEVERAL)) -> str:
        """An operand's reading, in parentheses when it is an and/or of several parts or an
        until-like operator (so that "a until b until c" cannot be read two ways)."""
        said = self.say(g, nested)
        return f"({said})" if isinstance(g, tuple) and g[0] in bracketed else said

    def patrol(self, recurrences: list[Formula]) -> str:
        """'patrol A and B' for G F a & G F b; 'patrol A, then B' for G F (a & F b)."""
        places = [_patrol(g) for g in recurrences]
        rounds = [", then ".join(self.name(p) for p in seq) for seq in places]
        return "patrol " + english_list(rounds)


def _joined(said: Sequence[str]) -> str:
    """Readings of parts in one sentence: with ", and " when a part has commas of its own."""
    return (", and " if any("," in s for s in said) else " and ").join(said)


def _trigger(f: Formula) -> tuple[list[Formula], list[Formula]] | None:
    """The trigger and the reaction of an implication a -> f, or of !a | f (negated literals
    on one side, the rest on the other); None for anything else."""
    if isinstance(f, tuple) and f[0] == "->":
        return [f[1]], [f[2]]
    if not (isinstance(f, tuple) and f[0] == "|"):
        return None
    operands = _flatten("|", f[1:])
    when = [a[1] for a in operands if _is_not_at(a)]
    what = [a for a in operands if not _is_not_at(a)]
    return (when, what) if when and what else None


def _conj_as_written(parts: Sequence[Formula]) -> Formula:
    """The binary left-nested conjunction of parts, as a parsed postfix has it (one part:
    itself)."""
    f = parts[0]
    for part in parts[1:]:
        f = ("&", f, part)
    return f


def english_list(items: Sequence[str], word: str = "and") -> str:
    """'A', 'A and B', 'A, B and C' (with another word than 'and' if asked: 'A or B')."""
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} {word} {items[-1]}"


def _conjuncts(f: Formula) -> list[Formula]:
    """The operands of nested conjunctions, in order."""
    if isinstance(f, tuple) and f[0] == "&":
        return [c for a in f[1:] for c in _conjuncts(a)]
    return [f]


def _patrol(f: Formula) -> list[str] | None:
    """The places of a recurrence G F (p1 & F (p2 & ...)) in order, else None."""
    if not (isinstance(f, tuple) and f[0] == "G" and isinstance(f[1], tuple) and f[1][0] == "F"):
        return None
    places: list[str] = []
    g = f[1][1]
    while not isinstance(g, str):
        if g[0] != "&" or len(g) != 3:
            return None
        here = [a for a in g[1:] if isinstance(a, str)]
        later = [a for a in g[1:] if isinstance(a, tuple) and a[0] == "F"]
        if len(here) != 1 or len(later) != 1:
            return None
        places.append(here[0])
        g = later[0][1]
    return places + [g]


def _is_literal(f: Formula) -> bool:
    """A proposition or a negated one: something that holds or not in the current state."""
    return isinstance(f, str) or _is_not_at(f)


def _is_not_at(f: Formula) -> bool:
    """A negated proposition: !p."""
    return isinstance(f, tuple) and f[0] == "!" and isinstance(f[1], str)


def _is_never(f: Formula) -> bool:
    """G !p: never at p."""
    return isinstance(f, tuple) and f[0] == "G" and _is_not_at(f[1])


def _is_keep_out(f: Formula) -> bool:
    """!p U g: keep out of p until g."""
    return isinstance(f, tuple) and f[0] == "U" and _is_not_at(f[1])
