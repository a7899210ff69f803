"""Whether the training search can find each pattern family's intent, and whether the
trajectories tell it from its rivals: on pattern data (`ltl-annotate --patterns N --seed S
--out DIR`), per family (+c: with an avoid clause) the share of instructions whose proposals
(`patterns.proposals` and `train.proposals` over the landmarks the instruction names, as
`train_general` calls them) hold a formula equivalent to the intent, the share where the intent
earns the full reward (`train_general.pattern_reward`), and the share where a non-equivalent
proposal or a hand-picked misreading (`misreadings`) earns it too: no trajectory separates them.

    nice -n 10 .venv/bin/python bench/pattern_rewards.py runs/audit [--limit N] [--show]
"""
from __future__ import annotations

import argparse
from collections import Counter, defaultdict
from pathlib import Path

from ltl_parser_node.annotate import PatternExample, read_patterns
from ltl_parser_node.patterns import proposals as pattern_proposals
from ltl_parser_node.semantics import equivalent
from ltl_parser_node.text import LandmarkMatcher, encode_text
from ltl_parser_node.train import proposals as route_proposals
from ltl_parser_node.train_general import SLOTS, pattern_reward
from ltl_planner_node import ltl

MAX_TOKENS = 64  # the general parser's (model.GENERAL_CONFIG)
MONA_SECONDS = 5


def misreadings(f: ltl.Formula) -> list[str]:
    """Readings a parser may give a pattern instruction whether or not the search proposes
    them, over each pair of f's landmarks both ways: a visit, a patrol, an end, the reactions
    with and without a visit to their trigger, a sequence, a wait and the avoidances."""
    props = sorted(ltl.propositions(f))
    out: list[ltl.Formula] = []
    for a in props:
        out += [("F", a), ("G", ("F", a)), ("F", ("G", a))]
        for b in (b for b in props if b != a):
            later, next_ = ("|", ("!", a), ("F", b)), ("|", ("!", a), ("X", b))
            out += [("G", ("|", ("!", a), b)), ("U", a, b), ("F", ("&", a, ("X", b))),
                    ("G", later), ("G", next_), ("&", ("G", later), ("F", a)),
                    ("&", ("G", next_), ("F", a)), ("F", ("&", a, ("F", b))),
                    ("&", ("F", a), ("F", b)), ("U", ("!", b), a),
                    ("G", ("|", ("!", a), ("G", ("!", b))))]
    return [ltl.to_postfix(g) for g in out]


def has_avoid_clause(example: PatternExample) -> bool:
    """task & constraint, the constraint (G !x, G !x & G !y or !x U a) over a landmark the
    task does not name: how the annotator attaches an avoid clause."""
    f = ltl.parse_postfix(example.formula)
    if example.family == "flight" or isinstance(f, str) or f[0] != "&":
        return False
    task, constraint = f[1], f[2]
    return bool(ltl.propositions(constraint) - ltl.propositions(task)) and (
        constraint[0] == "U" or (constraint[0] in ("G", "&")
                                 and "!" in ltl.to_postfix(constraint)))


def audit(example: PatternExample, mentioned: list[str]) -> tuple[bool, float, list[str]]:
    """(whether a proposal is the intent, the intent's reward, the other formulas that earn
    as much, proposals first)."""
    intent = ltl.parse_postfix(example.formula)
    own, named = ltl.simplify(intent), set(mentioned)
    proposed = set(pattern_proposals(mentioned, MAX_TOKENS)
                   + route_proposals(mentioned, MAX_TOKENS))
    reward = pattern_reward(example, example.formula, named)
    covered, ties = False, []
    candidates = proposed | set(misreadings(intent))
    for postfix in sorted(candidates, key=lambda p: (p not in proposed, p)):
        g = ltl.parse_postfix(postfix)
        if ltl.simplify(g) != own:
            earned = pattern_reward(example, postfix, named)
            if not (earned >= reward and earned > 0):
                continue
            if not equivalent(g, intent, timeout_s=MONA_SECONDS):
                ties.append(postfix)
                continue
        covered = covered or postfix in proposed
    return covered, reward, ties


def shape(postfix: str, mentioned: list[str]) -> str:
    """The postfix with the landmarks a, b, c ... in the order the instruction names them."""
    letters = {m: chr(ord("a") + i) for i, m in enumerate(mentioned)}
    return " ".join(letters.get(t, t) for t in postfix.split())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("patterns", type=Path, help="an ltl-annotate --patterns output folder")
    ap.add_argument("--limit", type=int, default=0, help="only the first N instructions")
    ap.add_argument("--show", action="store_true", help="print each tied instruction")
    args = ap.parse_args()
    maps, examples = read_patterns(args.patterns)
    matchers = {name: LandmarkMatcher(m.table()) for name, m in maps.items()}
    counts: dict[str, Counter] = defaultdict(Counter)
    tied_shapes: dict[str, Counter] = defaultdict(Counter)
    for example in examples[:args.limit or None]:
        family = example.family + ("+c" if has_avoid_clause(example) else "")
        mentioned = encode_text(example.utterance, matchers[example.map_name],
                                "canonical").mentioned[:SLOTS]
        covered, reward, ties = audit(example, mentioned)
        counts[family].update(n=1, covered=covered, full=reward == 1.0, tied=bool(ties))
        tied_shapes[family].update(shape(p, mentioned) for p in ties[:1])
        if args.show and ties:
            print(f"{family}: {example.utterance} | {ltl.to_infix(ltl.parse_postfix(ties[0]))}")
    print(f"{'family':30s} {'n':>5s} {'proposed':>9s} {'full':>6s} {'tied':>6s}")
    for family in sorted(counts):
        c = counts[family]
        print(f"{family:30s} {c['n']:5d} {c['covered'] / c['n']:9.2f} {c['full'] / c['n']:6.2f} "
              f"{c['tied'] / c['n']:6.2f}" + (f"  e.g. {tied_shapes[family].most_common(1)[0][0]}"
                                              if tied_shapes[family] else ""))


if __name__ == "__main__":
    main()
