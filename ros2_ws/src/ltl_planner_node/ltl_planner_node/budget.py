"""What a planning search may spend: product states expanded, and seconds from its start.

Searches count expansions with `Budget.spend`; the long computations inside one expansion
(an automaton step, a progression's normal form, a lower bound's distance tables) call
`Budget.check`, which raises `SearchCut` once the deadline has passed, so that no single step
can carry a search far past it.
"""
from __future__ import annotations

import math
import time


class SearchCut(Exception):
    """The deadline passed inside a computation; the computation is abandoned."""


class Budget:
    """Expansions and seconds a search may spend (seconds None: no deadline)."""

    def __init__(self, max_expansions: int, seconds: float | None):
        self.allowed = max_expansions
        self.seconds = seconds
        self.began = time.monotonic()
        self.until = math.inf if seconds is None else self.began + seconds
        self.expansions = 0
        self.exhausted: str | None = None  # "deadline" or "max_expansions" once spent

    def spend(self) -> bool:
        """Count one expansion; False (for good) once the expansions or the time are spent."""
        if self.exhausted is None:
            if self.expansions >= self.allowed:
                self.exhausted = "max_expansions"
            elif self.out_of_time():
                self.exhausted = "deadline"
            else:
                self.expansions += 1
        return self.exhausted is None

    def out_of_time(self) -> bool:
        return time.monotonic() >= self.until

    def check(self) -> None:
        """Raise SearchCut (and mark the budget spent) once the deadline has passed."""
        if self.out_of_time():
            self.exhausted = self.exhausted or "deadline"
            raise SearchCut(self.message())

    def remaining(self) -> "Budget":
        """A fresh budget of the same expansions for what is left of this one's time."""
        return Budget(self.allowed, None if self.seconds is None
                      else max(self.until - time.monotonic(), 1e-3))

    def message(self) -> str:
        elapsed = time.monotonic() - self.began
        if self.exhausted == "deadline":
            return (f"search budget exhausted after {elapsed:.2f} s (deadline={self.seconds:g} s; "
                    f"{self.expansions} product states expanded)")
        return (f"search budget exhausted: max_expansions={self.allowed} product states "
                f"expanded in {elapsed:.2f} s")
