"""How a landmark is named in formulas: the proposition `at_<slug>` true in its cell.

It lives with the map, which labels cells with it, and the LTL language (ltl_planner_node.ltl)
takes it from here, so the package graph has no cycle: ltl_planner_node depends on
osm_map_server, never the reverse.
"""
from __future__ import annotations

import re
import unicodedata

PROPOSITION_PREFIX = "at_"


def slug(name: str) -> str:
    """Lower-case ASCII words joined by '_': 'Café Pamplona' -> 'cafe_pamplona'."""
    ascii_name = unicodedata.normalize("NFKD", name).encode("ascii", "ignore").decode()
    return "_".join(re.findall(r"[a-z0-9]+", ascii_name.lower()))


def proposition(name: str) -> str:
    """The proposition that is true in a landmark's cell: 'at_' + slug(name)."""
    s = slug(name)
    if not s:
        raise ValueError(f"landmark name {name!r} has no letters or digits to make a proposition")
    return PROPOSITION_PREFIX + s
