"""SAIL route-instruction maps (MacMahon, Stankiewicz and Kuipers 2006) as pose graphs.

A SAIL map (``map-grid.xml``, ``map-jelly.xml``, ``map-l.xml``) is a set of intersections on an
integer grid, some holding one item (barstool, chair, easel, hatrack, lamp, sofa) and some
numbered (the positions instructions were written between), joined by one-step hall segments,
each with a floor (blue, brick, concrete, flower, grass, gravel, wood, yellow) and a wall
picture (butterfly, fish, tower). The map's ``xplus``/``xminus``/``yplus``/``yminus`` attributes
give the heading, in degrees, of each grid direction.

The walker's state is a pose (x, y, heading); its moves are FORWARD one segment (only along a
hall), LEFT (heading - 90) and RIGHT (heading + 90). `SailEnvironment.graph` is the directed
pose graph the planner searches: nodes are pose ids, FORWARD edges have length 1 (a segment),
turns `TURN_COST`, so the cheapest plan walks the fewest segments and then turns least.

Propositions name what a pose sees (decided from the three maps: every item, floor and wall
appears in each of them):

- ``at_object_<item>``: the pose's intersection holds the item (named for the parser by the
  item's everyday names, `ITEM_NAMES`, `spoken_names`);
- ``at_sees_<item>``: the item stands further along the hall ahead (in the line of sight);
- ``at_floor_<floor>``, ``at_wall_<wall>``: a hall with that floor / wall meets the intersection
  ("the intersection with the brick hall");
- ``at_facing_<floor>``, ``at_facing_<wall>``: the hall straight ahead has that floor / wall
  ("face the blue hall", "follow the fish hall");
- ``at_intersection`` (3 or 4 halls meet), ``at_corner`` (2 halls at a right angle),
  ``at_dead_end`` (1 hall), ``at_hall_end`` (no hall ahead: "to the end of the hall");
- ``at_position_<n>``: the intersection is the map's numbered position n ("position 5 is at
  the sofa"), named "position <n>" for the parser (`spoken_names`).

Instructions are egocentric ("turn left", "two segments forward"), so an instruction is planned
on `SailEnvironment.graph_from(start)`, the same graph with propositions relative to the pose
the instruction starts from added:

- ``at_heading_same``, ``at_heading_left``, ``at_heading_right``, ``at_heading_back``: the
  heading relative to the start heading;
- ``at_steps_<n>`` (n = 1..MAX_STEPS): the start intersection lies n segments straight behind
  the pose ("walk forward two segments": the pose two segments straight ahead, whichever way the
  walker turned first).

Both readers raise `MapError` with the file and the reason on bad input.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Iterable, NamedTuple, Sequence

import networkx as nx

from osm_map_server.environment import Environment, Landmark, MapError
from osm_map_server.propositions import proposition

HEADINGS = (0, 90, 180, 270)
ACTIONS = ("FORWARD", "LEFT", "RIGHT")
TURN_COST = 0.5
"""Cost of a quarter turn, in segments: a plan walks the fewest segments, then turns least."""
MAX_STEPS = 7
"""The longest straight walk `at_steps_<n>` names (the maps' longest hall has 7 segments)."""
MAX_MAP_BYTES = 2_000_000
_DIRECTIONS = {"xplus": (1, 0), "xminus": (-1, 0), "yplus": (0, 1), "yminus": (0, -1)}
RELATIVE_HEADINGS = {0: "at_heading_same", 270: "at_heading_left", 90: "at_heading_right",
                     180: "at_heading_back"}


class Node(NamedTuple):
    x: int
    y: int


class Pose(NamedTuple):
    x: int
    y: int
    heading: int

    @property
    def node(self) -> Node:
        return Node(self.x, self.y)


@dataclass(frozen=True)
class Hall:
    """One hall segment between two neighbouring intersections."""

    a: Node
    b: Node
    floor: str
    wall: str


@dataclass
class SailMap:
    """A SAIL map as read: intersections with their items, numbered positions, hall segments,
    and the grid step of each heading."""

    name: str
    items: dict[Node, str]  # every intersection; "" where it holds no item
    positions: dict[int, Node]
    halls: dict[frozenset[Node], Hall]
    steps: dict[int, tuple[int, int]]  # heading -> (dx, dy)

    def ahead(self, node: Node, heading: int) -> Node | None:
        """The intersection one hall segment ahead, or None where no hall goes that way."""
        dx, dy = self.steps[heading]
        nxt = Node(node.x + dx, node.y + dy)
        return nxt if frozenset((node, nxt)) in self.halls else None

    def hall(self, node: Node, heading: int) -> Hall | None:
        nxt = self.ahead(node, heading)
        return None if nxt is None else self.halls[frozenset((node, nxt))]

    def move(self, pose: Pose, action: str) -> Pose | None:
        """The pose after an action, or None for FORWARD into a wall."""
        if action == "LEFT":
            return Pose(pose.x, pose.y, (pose.heading - 90) % 360)
        if action == "RIGHT":
            return Pose(pose.x, pose.y, (pose.heading + 90) % 360)
        if action != "FORWARD":
            raise ValueError(f"unknown action {action!r} (one of {', '.join(ACTIONS)})")
        nxt = self.ahead(pose.node, pose.heading)
        return None if nxt is None else Pose(nxt.x, nxt.y, pose.heading)

    def halls_at(self, node: Node) -> list[tuple[int, Hall]]:
        """(heading, hall) of every hall leaving the intersection."""
        return [(h, hall) for h in HEADINGS if (hall := self.hall(node, h)) is not None]

    @property
    def floors(self) -> list[str]:
        return sorted({h.floor for h in self.halls.values()})

    @property
    def walls(self) -> list[str]:
        return sorted({h.wall for h in self.halls.values()})

    @property
    def objects(self) -> list[str]:
        return sorted({i for i in self.items.values() if i})


# --------------------------------------------------------------------------- reading

def read_sail_map(path: str | Path) -> SailMap:
    """Read a SAIL map XML file. Raises MapError naming the file and what is wrong."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_MAP_BYTES:
            raise MapError(f"SAIL map {path}: larger than {MAX_MAP_BYTES} bytes")
        root = ET.fromstring(path.read_bytes())
    except OSError as err:
        raise MapError(f"cannot read SAIL map {path}: {err.strerror or err}") from None
    except ET.ParseError as err:
        raise MapError(f"SAIL map {path} is not well-formed XML: {err}") from None
    if root.tag != "map":
        raise MapError(f"SAIL map {path}: the root element is <{root.tag}>, expected <map>")
    return _map_from(root, path)


def is_sail_map(path: str | Path) -> bool:
    """Whether an .xml file is a SAIL map (its root element is <map>), not OSM XML (<osm>)."""
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError:
        return False
    start = head.find(b"<", head.find(b"?>") + 1 if b"?>" in head else 0)
    return head[start:start + 5] in (b"<map ", b"<map>", b"<map\t", b"<map\n")


def _map_from(root: ET.Element, path: Path) -> SailMap:
    def fail(what: str) -> MapError:
        return MapError(f"SAIL map {path}: {what}")

    steps: dict[int, tuple[int, int]] = {}
    for attribute, step in _DIRECTIONS.items():
        try:
            heading = int(root.attrib[attribute])
        except (KeyError, ValueError):
            raise fail(f"<map> needs an integer heading attribute {attribute!r}") from None
        if heading not in HEADINGS or heading in steps:
            raise fail(f"<map {attribute}={heading}>: the four directions need the four "
                       f"headings {HEADINGS}, each once")
        steps[heading] = step
    items: dict[Node, str] = {}
    positions: dict[int, Node] = {}
    for element in root.iter("node"):
        node = _node(element.get("x"), element.get("y"), fail)
        if node in items:
            raise fail(f"node {node.x},{node.y} appears twice")
        items[node] = (element.get("item") or "").strip().lower()
        if element.get("id") is not None:
            try:
                number = int(element.get("id"))
            except ValueError:
                raise fail(f"node {node.x},{node.y} has a non-integer id "
                           f"{element.get('id')!r}") from None
            if number in positions:
                raise fail(f"position id {number} appears twice")
            positions[number] = node
    halls: dict[frozenset[Node], Hall] = {}
    for element in root.iter("edge"):
        ends = []
        for key in ("node1", "node2"):
            text = element.get(key) or ""
            parts = text.split(",")
            if len(parts) != 2:
                raise fail(f"edge {key}={text!r} is not 'x,y'")
            ends.append(_node(*parts, fail))
        a, b = ends
        if a not in items or b not in items:
            raise fail(f"edge {a.x},{a.y}-{b.x},{b.y} names an intersection with no <node>")
        if abs(a.x - b.x) + abs(a.y - b.y) != 1:
            raise fail(f"edge {a.x},{a.y}-{b.x},{b.y} does not join grid neighbours")
        floor, wall = (element.get(k, "").strip().lower() for k in ("floor", "wall"))
        if not floor or not wall:
            raise fail(f"edge {a.x},{a.y}-{b.x},{b.y} needs a floor and a wall")
        halls[frozenset((a, b))] = Hall(a, b, floor, wall)
    if not items or not halls:
        raise fail(f"{len(items)} nodes and {len(halls)} edges: a map needs both")
    return SailMap(root.get("name") or path.stem, items, positions, halls, steps)


def _node(x: str | None, y: str | None, fail) -> Node:
    try:
        return Node(int(str(x).strip()), int(str(y).strip()))
    except ValueError:
        raise fail(f"node coordinates {x!r},{y!r} are not integers") from None


# --------------------------------------------------------------------------- what a pose sees

def pose_propositions(sail: SailMap, pose: Pose) -> frozenset[str]:
    """The propositions of a pose that do not depend on where the instruction started."""
    node = pose.node
    props: set[str] = set()
    if sail.items[node]:
        props.add(proposition(f"object {sail.items[node]}"))
    halls = sail.halls_at(node)
    for _, hall in halls:
        props.update((proposition(f"floor {hall.floor}"), proposition(f"wall {hall.wall}")))
    ahead = sail.hall(node, pose.heading)
    if ahead is None:
        props.add("at_hall_end")
    else:
        props.update((proposition(f"facing {ahead.floor}"), proposition(f"facing {ahead.wall}")))
    props.update(proposition(f"sees {item}") for item in _items_ahead(sail, pose))
    props.update(proposition(f"position {n}") for n, at in sail.positions.items() if at == node)
    headings = [h for h, _ in halls]
    if len(halls) >= 3:
        props.add("at_intersection")
    elif len(halls) == 2 and (headings[1] - headings[0]) % 180:
        props.add("at_corner")
    elif len(halls) == 1:
        props.add("at_dead_end")
    return frozenset(props)


def _items_ahead(sail: SailMap, pose: Pose) -> list[str]:
    """Items further along the straight run of halls ahead."""
    seen, node = [], sail.ahead(pose.node, pose.heading)
    while node is not None:
        if sail.items[node]:
            seen.append(sail.items[node])
        node = sail.ahead(node, pose.heading)
    return seen


def relative_propositions(sail: SailMap, start: Pose, pose: Pose) -> frozenset[str]:
    """The propositions of a pose relative to the instruction's start pose."""
    props = {RELATIVE_HEADINGS[(pose.heading - start.heading) % 360]}
    back, node = (pose.heading + 180) % 360, pose.node
    for n in range(1, MAX_STEPS + 1):
        node = sail.ahead(node, back)
        if node is None:
            break
        if node == start.node:
            props.add(f"at_steps_{n}")
            break
    return frozenset(props)


NUMBER_WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine")

ITEM_NAMES: dict[str, tuple[str, ...]] = {
    "barstool": ("barstool", "bar stool", "stool"),
    "chair": ("chair",),
    "easel": ("easel",),
    "hatrack": ("hatrack", "hat rack", "coatrack", "coat rack"),
    "lamp": ("lamp",),
    "sofa": ("sofa", "couch", "bench"),
}
"""The English names people give each item of the maps, its map name first (an item not listed
is named by its map name alone). The route writers seldom use the map's names: across the
three .settrc files "stool" is on 67 lines and "barstool" on none, "coat rack" on 40, and
"bench" on 74 lines against 21 for "sofa". "Bench" is the sofa: of the grid map's 27
sentences saying bench, 22 have the sofa on the follower's path or in sight ahead of it (no
other item is in more than 19), and 25 of L's 41 end at it. The
data's misspellings are no names ("aesal" for easel stays unread; the matcher's typo
allowance reads only the near ones)."""


def plural(name: str) -> str:
    """The English plural of an item name ("bench" -> "benches", "bar stool" -> "bar stools")."""
    return name + ("es" if name.endswith(("s", "x", "ch", "sh")) else "s")


def item_names(item: str) -> list[str]:
    """The names an item is read by: each of its `ITEM_NAMES` and its plural."""
    return [form for name in ITEM_NAMES.get(item, (item,)) for form in (name, plural(name))]


def spoken_names(props: Iterable[str]) -> dict[str, list[str]]:
    """{proposition: names} for the parser's name matcher: a numbered position is said
    "position 5" or "position five" (written as one word, so that neither "position" nor
    "five" alone is a partial name of it); an item at the pose's intersection by its
    `item_names` ("the hatrack", "the coat rack", "the stools"), so the parser copies the item
    it reads rather than learning each item word apart. The rest has no single name ("blue" is
    the floor here, or the hall ahead; "the sofa" is here or further down the hall), so those
    are learnt from the words around them."""
    names: dict[str, list[str]] = {}
    for prop in props:
        number = prop.removeprefix("at_position_")
        item = prop.removeprefix("at_object_")
        if number != prop and number.isdigit():
            spelled = [NUMBER_WORDS[int(number)]] if int(number) < len(NUMBER_WORDS) else []
            names[prop] = [f"position{n}" for n in [number, *spelled]]
        elif item != prop:
            names[prop] = item_names(item)
        else:
            names[prop] = []
    return names


def proposition_names(sail: SailMap) -> list[str]:
    """Every proposition a pose of this map can have, start-relative ones included."""
    static = set().union(*(pose_propositions(sail, Pose(*n, h)) for n in sail.items
                           for h in HEADINGS))
    relative = set(RELATIVE_HEADINGS.values()) | {f"at_steps_{n}"
                                                  for n in range(1, MAX_STEPS + 1)}
    return sorted(static | relative)


# --------------------------------------------------------------------------- the environment

@dataclass
class SailEnvironment(Environment):
    """A SAIL map as an Environment: `graph` is the directed pose graph (node ids 0..4N-1) with
    each pose's `pose`, `enu` (x east, y south, one unit a segment), `props` (what it sees) and
    `landmark` (the item it stands at, or None); edges have `length` and `action`."""

    sail: SailMap | None = None
    poses: list[Pose] = field(default_factory=list)

    @cached_property
    def pose_ids(self) -> dict[Pose, int]:
        return {pose: i for i, pose in enumerate(self.poses)}

    def pose_id(self, pose: Sequence[int]) -> int:
        """The graph node of a pose; KeyError naming the pose if the map has no such pose."""
        try:
            return self.pose_ids[Pose(*pose)]
        except (KeyError, TypeError):
            raise KeyError(f"{tuple(pose)} is not a pose of SAIL map {self.name!r} (x, y of an "
                           f"intersection, heading one of {HEADINGS})") from None

    def graph_from(self, start: Pose | Sequence[int]) -> nx.DiGraph:
        """The pose graph labelled for an instruction given at `start`: what each pose sees
        plus where it lies relative to the start. One graph per start pose, built once."""
        start = Pose(*start)
        self.pose_id(start)
        graph = self._relative_graphs.get(start)
        if graph is None:
            graph = self.graph.copy()
            for i, pose in enumerate(self.poses):
                graph.nodes[i]["props"] = (self.graph.nodes[i]["props"]
                                           | relative_propositions(self.sail, start, pose))
            self._relative_graphs[start] = graph
        return graph

    @cached_property
    def _relative_graphs(self) -> dict[Pose, nx.DiGraph]:
        return {}

    def poses_of(self, ids: Iterable[int]) -> list[Pose]:
        return [self.poses[i] for i in ids]

    @property
    def propositions(self) -> list[str]:
        """Every proposition of this map (start-relative ones included), sorted."""
        return proposition_names(self.sail)


def sail_environment(name: str, path: str | Path, turn_cost: float = TURN_COST) -> SailEnvironment:
    """Read a SAIL map into its environment. Raises MapError."""
    sail = read_sail_map(path)
    poses = [Pose(node.x, node.y, h) for node in sorted(sail.items) for h in HEADINGS]
    ids = {pose: i for i, pose in enumerate(poses)}
    graph = nx.DiGraph()
    for i, pose in enumerate(poses):
        item = sail.items[pose.node]
        graph.add_node(i, pose=pose, enu=(float(pose.x), float(-pose.y)),
                       props=pose_propositions(sail, pose), landmark=item or None)
    for i, pose in enumerate(poses):
        for action in ACTIONS:
            after = sail.move(pose, action)
            if after is not None:
                graph.add_edge(i, ids[after], action=action,
                               length=1.0 if action == "FORWARD" else float(turn_cost))
    landmarks = [Landmark(item, proposition(f"object {item}"), 0.0, 0.0, ids[Pose(*node, 0)],
                          tuple(item_names(item)[1:]))
                 for node, item in sorted(sail.items.items()) if item]
    xs = [n.x for n in sail.items]
    ys = [-n.y for n in sail.items]
    region = ((min(xs) - 1.0, min(ys) - 1.0), (max(xs) + 1.0, min(ys) - 1.0),
              (max(xs) + 1.0, max(ys) + 1.0), (min(xs) - 1.0, max(ys) + 1.0))
    first = sail.positions[min(sail.positions)] if sail.positions else min(sail.items)
    return SailEnvironment(name, (0.0, 0.0), landmarks, graph, ids[Pose(*first, 0)], region,
                           str(path), {"source": str(path), "kind": "sail",
                                       "turn_cost": float(turn_cost)},
                           sail=sail, poses=poses)


def sail_summary(env: SailEnvironment) -> dict:
    """What `osm-map info` reports for a SAIL map: counts, items, positions, propositions."""
    sail = env.sail
    return {"name": env.name, "kind": "sail", "source": env.source,
            "intersections": len(sail.items), "hall_segments": len(sail.halls),
            "poses": env.graph.number_of_nodes(), "moves": env.graph.number_of_edges(),
            "turn_cost": env.params["turn_cost"],
            "items": [{"item": item, "x": n.x, "y": n.y} for n, item in sorted(sail.items.items())
                      if item],
            "positions": {str(k): [n.x, n.y] for k, n in sorted(sail.positions.items())},
            "floors": sail.floors, "walls": sail.walls, "propositions": env.propositions}


def format_sail_summary(info: dict) -> str:
    items = ", ".join(f"{i['item']} ({i['x']},{i['y']})" for i in info["items"])
    positions = ", ".join(f"{k} ({x},{y})" for k, (x, y) in info["positions"].items())
    return "\n".join([
        f"{info['name']}: {info['intersections']} intersections, {info['hall_segments']} hall "
        f"segments, {info['poses']} poses, {info['moves']} moves (turn cost "
        f"{info['turn_cost']:g} segment)",
        f"items: {items}", f"numbered positions: {positions}",
        f"floors: {', '.join(info['floors'])}; walls: {', '.join(info['walls'])}",
        f"{len(info['propositions'])} propositions: {' '.join(info['propositions'])}"])
