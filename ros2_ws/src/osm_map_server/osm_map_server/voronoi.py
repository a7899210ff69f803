"""The Voronoi cell graph of a bounded region, as in the paper: seeds are the landmarks plus
seeded random points, cells are clipped to the region, and two cells are adjacent when they
share a stretch of border inside it. Works in local ENU metres only (no geodesy here)."""
from __future__ import annotations

import math

import networkx as nx
import numpy as np
import shapely
from scipy.spatial import Voronoi


def circle_region(radius: float) -> shapely.Polygon:
    """A disc about the origin, as a 128-gon."""
    return shapely.Point(0.0, 0.0).buffer(radius, quad_segs=32)


def square_region(half_side: float) -> shapely.Polygon:
    return shapely.box(-half_side, -half_side, half_side, half_side)


def random_points(region: shapely.Polygon, count: int, seed: int) -> np.ndarray:
    """count points uniform in the region (rejection sampling in its bounding box)."""
    rng = np.random.default_rng(seed)
    minx, miny, maxx, maxy = region.bounds
    shapely.prepare(region)
    found = np.empty((0, 2))
    while len(found) < count:
        batch = rng.uniform((minx, miny), (maxx, maxy), size=(2 * (count - len(found)) + 16, 2))
        found = np.vstack([found, batch[shapely.contains_xy(region, batch[:, 0], batch[:, 1])]])
    return found[:count]


def build_cell_graph(region: shapely.Polygon, anchors: np.ndarray, n_random: int,
                     seed: int) -> nx.Graph:
    """Cell graph over the anchors (cells 0..k-1, in order) plus n_random seeded points.

    Nodes carry `enu` (the seed point, metres) and `polygon` (the clipped cell outline);
    edges carry `length` (metres between the two seed points) and join cells whose seeds see
    each other across their shared border. Raises ValueError when an
    anchor is outside the region or two anchors coincide.
    """
    anchors = np.asarray(anchors, dtype=float).reshape(-1, 2)
    if not shapely.contains_xy(region, anchors[:, 0], anchors[:, 1]).all():
        raise ValueError("every anchor point must lie inside the region")
    seeds = np.vstack([anchors, random_points(region, n_random, seed)])
    _check_distinct(seeds, len(anchors))
    n = len(seeds)
    vertices, regions, ridge_points, ridge_vertices = _voronoi(region, seeds)
    cells = shapely.intersection(
        np.array([shapely.Polygon(vertices[r]) for r in regions], dtype=object), region)
    keep = (ridge_points < n).all(axis=1)
    ridges, ridge_verts = ridge_points[keep], ridge_vertices[keep]
    borders = shapely.intersection(shapely.linestrings(vertices[ridge_verts]), region)
    # Neighbours only where the straight flight between the two seeds stays in their two
    # cells: the midpoint lies on their shared border (the Gabriel condition). Otherwise a
    # drone flying the edge would cross a third cell, perhaps one it was told to avoid.
    midpoints = shapely.points((seeds[ridges[:, 0]] + seeds[ridges[:, 1]]) / 2)
    shared = (shapely.length(borders) > 1e-6) & (shapely.distance(midpoints, borders) < 1e-6)

    graph = nx.Graph()
    for i, (point, cell) in enumerate(zip(seeds, cells)):
        outline = tuple((round(x, 2), round(y, 2)) for x, y in cell.exterior.coords[:-1])
        graph.add_node(i, enu=(float(point[0]), float(point[1])), polygon=outline)
    for a, b in ridges[shared]:
        graph.add_edge(int(a), int(b), length=float(np.linalg.norm(seeds[a] - seeds[b])))
    if n > 1 and not nx.is_connected(graph):
        raise ValueError("the cell graph is not connected (is the region convex?)")
    return graph


def _check_distinct(seeds: np.ndarray, n_anchors: int) -> None:
    """Coinciding seeds would leave a landmark without a cell of its own."""
    rounded = np.round(seeds, 3)
    if len(np.unique(rounded, axis=0)) < len(seeds):
        _, first = np.unique(rounded, axis=0, return_index=True)
        dup = sorted(set(range(len(seeds))) - set(first.tolist()))[0]
        raise ValueError(f"seed point {dup} coincides with another "
                         f"({'an anchor' if dup < n_anchors else 'a random point'})")


def _voronoi(region: shapely.Polygon, seeds: np.ndarray):
    """Voronoi diagram with four far guard points, so every real seed's cell is finite."""
    minx, miny, maxx, maxy = region.bounds
    cx, cy, reach = (minx + maxx) / 2, (miny + maxy) / 2, 10 * max(maxx - minx, maxy - miny, 1)
    guards = np.array([[cx - reach, cy - reach], [cx + reach, cy - reach],
                       [cx + reach, cy + reach], [cx - reach, cy + reach]])
    vor = Voronoi(np.vstack([seeds, guards]))
    regions = [vor.regions[vor.point_region[i]] for i in range(len(seeds))]
    if any(-1 in r or len(r) < 3 for r in regions):
        raise ValueError("degenerate Voronoi diagram")
    ridge_vertices = np.array([rv if -1 not in rv else [0, 0] for rv in vor.ridge_vertices])
    return vor.vertices, regions, vor.ridge_points, ridge_vertices


def cell_size_to_count(region: shapely.Polygon, cell_size: float, n_anchors: int) -> int:
    """Random seeds needed so cells average cell_size × cell_size metres."""
    return max(0, math.ceil(region.area / (cell_size * cell_size)) - n_anchors)
