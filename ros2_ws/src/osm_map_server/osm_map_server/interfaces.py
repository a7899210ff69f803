"""What the map server puts on the wire: topic names, QoS, and the JSON of `/map/graph`.

`/map/graph` (std_msgs/String, latched) carries one JSON object:

    schema      "osm_map_server/graph@1"
    name        environment name (str)
    origin      {"lat": float, "lon": float}: the ENU frame origin (frame "map")
    home_cell   int: the cell containing the origin
    region      [[east, north], ...]: outline of the bounded area, ENU metres
    source      str | null: the OSM file the map came from
    params      {...}: the parameters it was built with (center, radius, shape, n_seeds, seed...)
    landmarks   [{"name": str, "proposition": str, "lat": float, "lon": float, "cell": int,
                  "aliases": [str], "source_id": int | null}]
    cells       [{"id": int (= index), "enu": [e, n], "latlon": [lat, lon], "props": [str],
                  "landmark": str | null, "polygon": [[e, n], ...] (clipped cell outline)}]
    edges       [[a, b, length_m], ...]: cell adjacency, undirected

`/map/markers` (visualization_msgs/MarkerArray, latched, frame "map"): cell outlines, landmark
spheres and text labels.

`check_keys` is the one key/type checker for every package's JSON payloads.
"""
from __future__ import annotations

import math
from typing import Any

import networkx as nx
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from osm_map_server.environment import (MAX_CELLS, Environment, Landmark, MapError,
                                        is_latlon)
from osm_map_server.safe_json import PayloadError, read_json, write_json

# The nullable kinds of `check_keys` (type(None) admits JSON null), for every package's keys.
OPTIONAL_STR = (str, type(None))
OPTIONAL_INT = (int, type(None))
OPTIONAL_FLOAT = (float, type(None))
OPTIONAL_BOOL = (bool, type(None))

GRAPH_TOPIC = "/map/graph"
MARKERS_TOPIC = "/map/markers"
MAP_FRAME = "map"
SCHEMA = "osm_map_server/graph@1"
# Publisher and subscriber both use this, so a late subscriber still gets the map.
LATCHED_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)

GRAPH_KEYS = {"schema": str, "name": str, "origin": dict, "home_cell": int, "region": list,
              "source": OPTIONAL_STR, "params": dict, "landmarks": list, "cells": list,
              "edges": list}
ORIGIN_KEYS = {"lat": float, "lon": float}
LANDMARK_KEYS = {"name": str, "proposition": str, "lat": float, "lon": float, "cell": int,
                 "aliases": list, "source_id": OPTIONAL_INT}
CELL_KEYS = {"id": int, "enu": list, "latlon": list, "props": list, "landmark": OPTIONAL_STR,
             "polygon": list}
MAX_GRAPH_CHARS = 512 * MAX_CELLS
"""Largest /map/graph accepted: a cell takes about 300 characters (polygon included)."""


def _type_names(expected: type | tuple[type, ...]) -> str:
    kinds = expected if isinstance(expected, tuple) else (expected,)
    return " or ".join("null" if k is type(None) else k.__name__ for k in kinds)


def _is_instance(value: Any, expected: type | tuple[type, ...]) -> bool:
    """isinstance, except that bool is not a number and an int is an acceptable float."""
    kinds = expected if isinstance(expected, tuple) else (expected,)
    if isinstance(value, bool):
        return bool in kinds
    return any(isinstance(value, k) or (k is float and isinstance(value, int)) for k in kinds)


def check_keys(payload: Any, required: dict[str, type | tuple[type, ...]],
               what: str) -> dict:
    """Return payload if it is a dict holding every required key with a value of its type
    (a type or a tuple of types; type(None) allows null); else raise PayloadError naming
    `what` and the first offending key. Extra keys are allowed (forward compatibility)."""
    if not isinstance(payload, dict):
        raise PayloadError(f"{what}: expected a JSON object, got {type(payload).__name__}")
    for key, expected in required.items():
        if key not in payload:
            raise PayloadError(f"{what}: missing key {key!r}")
        if not _is_instance(payload[key], expected):
            raise PayloadError(f"{what}: key {key!r} must be {_type_names(expected)}, got "
                               f"{type(payload[key]).__name__} {payload[key]!r:.60}")
    return payload


def _json_value(value: Any) -> Any:
    """Parameters as plain JSON (tuples become lists)."""
    return list(value) if isinstance(value, tuple) else value


def environment_to_json(env: Environment) -> str:
    """The `/map/graph` payload of an environment."""
    g = env.graph
    cells = [{"id": i, "enu": list(g.nodes[i]["enu"]), "latlon": list(g.nodes[i]["latlon"]),
              "props": sorted(g.nodes[i]["props"]), "landmark": g.nodes[i]["landmark"],
              "polygon": [list(p) for p in g.nodes[i].get("polygon", ())]}
             for i in range(len(g))]
    payload = {
        "schema": SCHEMA, "name": env.name,
        "origin": {"lat": env.origin[0], "lon": env.origin[1]},
        "home_cell": env.home_cell, "region": [list(p) for p in env.region],
        "source": env.source, "params": {k: _json_value(v) for k, v in env.params.items()},
        "landmarks": [{"name": lm.name, "proposition": lm.proposition, "lat": lm.lat,
                       "lon": lm.lon, "cell": lm.cell, "aliases": list(lm.aliases),
                       "source_id": lm.source_id} for lm in env.landmarks],
        "cells": cells,
        "edges": [[a, b, d["length"]] for a, b, d in sorted(g.edges(data=True))],
    }
    return write_json(payload)


def _pair(value: Any, what: str) -> tuple[float, float]:
    if not (isinstance(value, list) and len(value) == 2
            and all(_is_instance(v, float) and math.isfinite(v) for v in value)):
        raise PayloadError(f"{what} must be a pair of numbers, got {value!r:.60}")
    return float(value[0]), float(value[1])


def environment_from_json(text: str | bytes) -> Environment:
    """Rebuild an Environment from `/map/graph` JSON, checking keys, types and references.
    Raises MapError with the first problem found."""
    try:
        return _environment_from_payload(read_json(text, GRAPH_TOPIC, max_chars=MAX_GRAPH_CHARS))
    except PayloadError as err:
        raise MapError(str(err)) from None


def _environment_from_payload(payload: Any) -> Environment:
    check_keys(payload, GRAPH_KEYS, "map graph")
    if payload["schema"] != SCHEMA:
        raise PayloadError(f"map graph: schema {payload['schema']!r}, expected {SCHEMA!r}")
    origin = check_keys(payload["origin"], ORIGIN_KEYS, "map graph origin")
    if not is_latlon(origin["lat"], origin["lon"]):
        raise PayloadError(f"map graph: origin {origin['lat']}, {origin['lon']} is not a "
                           "latitude/longitude")
    if len(payload["cells"]) > MAX_CELLS:
        raise PayloadError(f"map graph: {len(payload['cells']):,} cells, at most {MAX_CELLS:,}")
    graph = nx.Graph()
    for i, cell in enumerate(payload["cells"]):
        check_keys(cell, CELL_KEYS, f"map graph cell {i}")
        if cell["id"] != i:
            raise PayloadError(f"map graph: cell at index {i} has id {cell['id']}")
        graph.add_node(i, enu=_pair(cell["enu"], f"cell {i} enu"),
                       latlon=_pair(cell["latlon"], f"cell {i} latlon"),
                       props=frozenset(map(str, cell["props"])), landmark=cell["landmark"],
                       polygon=tuple(_pair(p, f"cell {i} polygon vertex")
                                     for p in cell["polygon"]))
    n = len(graph)
    for edge in payload["edges"]:
        if not (isinstance(edge, list) and len(edge) == 3 and all(
                _is_instance(v, int) and 0 <= v < n for v in edge[:2])
                and _is_instance(edge[2], float) and edge[2] >= 0):
            raise PayloadError(f"map graph: edge must be [cell, cell, length] with cells in "
                               f"0..{n - 1} and a length in metres, got {edge!r:.60}")
        graph.add_edge(edge[0], edge[1], length=float(edge[2]))
    landmarks = []
    for i, item in enumerate(payload["landmarks"]):
        check_keys(item, LANDMARK_KEYS, f"map graph landmark {i}")
        if not (0 <= item["cell"] < n and graph.nodes[item["cell"]]["landmark"] == item["name"]):
            raise PayloadError(f"map graph: landmark {item['name']!r} names cell {item['cell']}, "
                               "which is not its cell")
        landmarks.append(Landmark(item["name"], item["proposition"], float(item["lat"]),
                                  float(item["lon"]), item["cell"],
                                  tuple(map(str, item["aliases"])), item["source_id"]))
    if not 0 <= payload["home_cell"] < n:
        raise PayloadError(f"map graph: home_cell {payload['home_cell']} is not a cell")
    return Environment(payload["name"], (float(origin["lat"]), float(origin["lon"])), landmarks,
                       graph, payload["home_cell"],
                       tuple(_pair(p, "region vertex") for p in payload["region"]),
                       payload["source"], dict(payload["params"]))
