"""Map pictures: OSM streets and buildings (when the environment came from an OSM file), the
Voronoi cells, labelled landmarks, and optionally a planned cell path and a flown track.

    render_map(load_environment("helsinki"), "helsinki.png", path_cells=[...])
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.patheffects as effects  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402

from osm_map_server.environment import Environment  # noqa: E402
from osm_map_server.osm import read_osm  # noqa: E402

if TYPE_CHECKING:
    from osm_map_server.sail import SailEnvironment

PAPER = "#f4f1ea"
BUILDING, BUILDING_EDGE = "#d9d0c9", "#bfb4ab"
PARK, WATER = "#cfe6c1", "#aad3df"
STREET, STREET_CASING = "#ffffff", "#b3aa9e"
CELL_EDGE = "#5b6b8c"
LANDMARK_FILL = "#f2a65a"
LANDMARK_DOT = "#c0392b"
PATH_COLOUR, TRACK_COLOUR = "#1f5fbf", "#8e24aa"
_HALO = [effects.withStroke(linewidth=3, foreground="white")]


def render_map(env: Environment, out: str | Path, path_cells: Sequence[int] | None = None,
               track_latlon: Sequence[tuple[float, float]] | None = None,
               title: str | None = None) -> Path:
    """Draw the environment to a PNG at `out` and return its path."""
    fig, ax = plt.subplots(figsize=(10, 10), dpi=110)
    region = np.array(env.region)
    clip = PolygonPatch(region, closed=True, transform=ax.transData, facecolor=PAPER,
                        edgecolor="#444444", linewidth=1.5, zorder=0)
    ax.add_patch(clip)
    if env.source:
        _draw_osm(ax, env, clip)
    _draw_cells(ax, env, clip)
    if path_cells:
        _draw_path(ax, env, list(path_cells))
    if track_latlon:
        track = env.frame.to_enu_many(*np.array(track_latlon, dtype=float).T)
        ax.plot(track[:, 0], track[:, 1], color=TRACK_COLOUR, linewidth=2, linestyle="--",
                zorder=6, label="flown track")
    _draw_landmarks(ax, env, fig)
    _draw_furniture(ax, env, region)
    ax.set_title(title or f"{env.name}: {len(env.landmarks)} landmarks, "
                 f"{env.graph.number_of_nodes()} cells", fontsize=13)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 0.86), fontsize=9, frameon=False)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight", facecolor="white")
    plt.close(fig)
    return out


def _draw_osm(ax, env: Environment, clip) -> None:
    """Buildings, parks, water, streets and railways of the source file, clipped to the region."""
    south, west, north, east = env.bounds
    pad = 0.002
    ways = read_osm(env.source, (south - pad, west - pad, north + pad, east + pad)).ways
    frame = env.frame
    shapes: dict[str, list[np.ndarray]] = {}
    for way in ways:
        key = "major" if way.major else way.kind
        shapes.setdefault(key, []).append(frame.to_enu_many(*np.array(way.latlon).T))
    layers = [
        PolyCollection(shapes.get("park", []), facecolor=PARK, edgecolor="none", zorder=1),
        PolyCollection(shapes.get("water", []), facecolor=WATER, edgecolor="none", zorder=1),
        PolyCollection(shapes.get("building", []), facecolor=BUILDING, edgecolor=BUILDING_EDGE,
                       linewidth=0.4, zorder=2),
        LineCollection(shapes.get("highway", []), colors=STREET_CASING, linewidths=3.2,
                       zorder=2.1),
        LineCollection(shapes.get("major", []), colors=STREET_CASING, linewidths=6, zorder=2.1),
        LineCollection(shapes.get("highway", []), colors=STREET, linewidths=2.2, zorder=2.2),
        LineCollection(shapes.get("major", []), colors="#fbe9b7", linewidths=4.8, zorder=2.2),
        LineCollection(shapes.get("railway", []), colors="#777777", linewidths=1.0,
                       linestyles=(0, (4, 2)), zorder=2.3),
    ]
    for layer in layers:
        layer.set_clip_path(clip)
        ax.add_collection(layer)


def _draw_cells(ax, env: Environment, clip) -> None:
    outlines = [np.array(env.graph.nodes[c]["polygon"]) for c in env.graph]
    landmark_cells = [np.array(env.graph.nodes[lm.cell]["polygon"]) for lm in env.landmarks]
    ax.add_collection(PolyCollection(landmark_cells, facecolor=LANDMARK_FILL, alpha=0.45,
                                     edgecolor="none", zorder=3))
    borders = PolyCollection(outlines, facecolor="none", edgecolor=CELL_EDGE, linewidth=0.5,
                             alpha=0.55, zorder=3.1)
    borders.set_clip_path(clip)
    ax.add_collection(borders)
    home = env.graph.nodes[env.home_cell]["enu"]
    ax.plot(*home, marker="^", color="#2e7d32", markersize=16, markeredgecolor="white",
            zorder=8.9, linestyle="none", label="home cell (origin)")


def _draw_path(ax, env: Environment, cells: list[int]) -> None:
    xy = np.array([env.graph.nodes[c]["enu"] for c in cells])
    ax.plot(xy[:, 0], xy[:, 1], color="white", linewidth=6, zorder=5, solid_capstyle="round")
    ax.plot(xy[:, 0], xy[:, 1], color=PATH_COLOUR, linewidth=3.2, zorder=5.1,
            solid_capstyle="round", label="planned path")
    for (x0, y0), (x1, y1) in list(zip(xy, xy[1:]))[::max(1, len(xy) // 6)]:
        ax.annotate("", xy=((x0 + x1) / 2 + (x1 - x0) * 0.05, (y0 + y1) / 2 + (y1 - y0) * 0.05),
                    xytext=((x0 + x1) / 2, (y0 + y1) / 2), zorder=5.2,
                    arrowprops=dict(arrowstyle="-|>", color=PATH_COLOUR, mutation_scale=16))
    ax.plot(*xy[0], marker="o", markersize=13, color="#2e7d32", markeredgecolor="white",
            zorder=8, linestyle="none", label="start")
    ax.plot(*xy[-1], marker="*", markersize=18, color="#c62828", markeredgecolor="white",
            zorder=8, linestyle="none", label="goal")


def _draw_landmarks(ax, env: Environment, fig) -> None:
    """Dots and names; each name goes at the first of eight offsets where it overlaps no
    earlier name (greedy, in landmark order, so the picture is deterministic)."""
    xy = np.array([env.graph.nodes[lm.cell]["enu"] for lm in env.landmarks])
    ax.scatter(xy[:, 0], xy[:, 1], s=28, color=LANDMARK_DOT, edgecolor="white", zorder=9,
               label="landmark (shaded: its cell)")
    _frame_axes(ax, np.array(env.region))
    renderer = fig.canvas.get_renderer()
    offsets = [(6, 4), (6, -12), (-6, 4), (-6, -12), (0, 10), (0, -18), (12, 14), (-12, -22)]
    placed = []
    for lm, (x, y) in zip(env.landmarks, xy):
        for dx, dy in offsets:
            text = ax.annotate(lm.name, (x, y), xytext=(dx, dy), textcoords="offset points",
                               fontsize=8.5, fontweight="bold", color="#222222",
                               ha="left" if dx >= 0 else "right", zorder=10,
                               path_effects=_HALO)
            box = text.get_window_extent(renderer).expanded(1.02, 1.1)
            if not any(box.overlaps(other) for other in placed) or (dx, dy) == offsets[-1]:
                placed.append(box)
                break
            text.remove()


def _frame_axes(ax, region: np.ndarray) -> None:
    (minx, miny), (maxx, maxy) = region.min(axis=0), region.max(axis=0)
    margin = 0.04 * max(maxx - minx, maxy - miny)
    ax.set_xlim(minx - margin, maxx + margin)
    ax.set_ylim(miny - margin, maxy + margin)
    ax.set_aspect("equal")


def _draw_furniture(ax, env: Environment, region: np.ndarray) -> None:
    """Scale bar under the region and north arrow beside the axes (so they hide no landmark),
    axis labels in metres east/north of the origin."""
    (minx, miny), (maxx, maxy) = region.min(axis=0), region.max(axis=0)
    span = max(maxx - minx, maxy - miny)
    margin = 0.04 * span  # as in _frame_axes
    bar = next(b for b in (10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10_000, 1e9)
               if b >= span / 6)
    x0, y0 = minx, miny - margin / 2
    ax.plot([x0, x0 + bar], [y0, y0], color="black", linewidth=3, zorder=11,
            solid_capstyle="butt")
    ax.text(x0 + bar + 0.01 * span, y0, f"{bar:g} m", va="center", fontsize=9, zorder=11)
    ax.annotate("", xy=(1.03, 1.0), xytext=(1.03, 0.92), xycoords="axes fraction",
                arrowprops=dict(arrowstyle="-|>", color="black", linewidth=1.5))
    ax.text(1.03, 0.9, "N", transform=ax.transAxes, ha="center", va="top", fontsize=12,
            fontweight="bold")
    ax.set_xlabel(f"metres east of {env.origin[0]:.5f}, {env.origin[1]:.5f}")
    ax.set_ylabel("metres north")
    ax.tick_params(labelsize=8)


FLOOR_COLOURS = {"blue": "#3f6fd1", "brick": "#b0503a", "concrete": "#a7a7a7",
                 "flower": "#f09cc6", "grass": "#5fb548", "gravel": "#555555",
                 "wood": "#9c6b3a", "yellow": "#f0cf2e"}
WALL_MARKS = {"butterfly": "B", "fish": "F", "tower": "T"}


def render_sail(env: SailEnvironment, out: str | Path, path_cells: Sequence[int] | None = None,
                title: str | None = None) -> Path:
    """Draw a SAIL map: halls coloured by floor and lettered by wall picture, items, numbered
    positions, and optionally a planned pose path (an arrow per pose)."""
    sail = env.sail
    fig, ax = plt.subplots(figsize=(9, 9), dpi=110)
    xy = {node: (node.x, -node.y) for node in sail.items}
    for hall in sail.halls.values():
        (x0, y0), (x1, y1) = xy[hall.a], xy[hall.b]
        ax.plot([x0, x1], [y0, y1], color=FLOOR_COLOURS.get(hall.floor, "#cccccc"),
                linewidth=9, solid_capstyle="butt", zorder=2)
        ax.text((x0 + x1) / 2 + 0.12 * (y1 - y0), (y0 + y1) / 2 + 0.12 * (x1 - x0),
                WALL_MARKS.get(hall.wall, hall.wall[:1].upper()), fontsize=7, ha="center",
                va="center", color="#333333", zorder=3)
    ax.scatter(*zip(*xy.values()), s=30, color="white", edgecolor="#333333", zorder=4)
    for node, item in sail.items.items():
        if item:
            ax.annotate(item, xy[node], xytext=(5, 5), textcoords="offset points", fontsize=8.5,
                        fontweight="bold", zorder=6, path_effects=_HALO)
    for number, node in sail.positions.items():
        ax.annotate(str(number), xy[node], xytext=(-9, -12), textcoords="offset points",
                    fontsize=8, color="white", zorder=6, ha="center",
                    bbox=dict(boxstyle="circle,pad=0.2", facecolor="#2e7d32", edgecolor="none"))
    if path_cells:
        _draw_pose_path(ax, env, list(path_cells))
    for floor, colour in FLOOR_COLOURS.items():
        ax.plot([], [], color=colour, linewidth=6, label=f"floor: {floor}")
    for wall, mark in WALL_MARKS.items():
        ax.plot([], [], linestyle="none", marker=f"${mark}$", color="#333333",
                label=f"wall: {wall}")
    ax.plot([], [], linestyle="none", marker="o", color="#2e7d32", label="numbered position")
    ax.set_aspect("equal")
    ax.margins(0.08)
    ax.set_xticks(sorted({n.x for n in sail.items}))
    ax.set_yticks(sorted({-n.y for n in sail.items}), [str(-v) for v in
                                                       sorted({-n.y for n in sail.items})])
    ax.set_xlabel("x (heading %d)" % next(h for h, s in sail.steps.items() if s == (1, 0)))
    ax.set_ylabel("y (heading %d)" % next(h for h, s in sail.steps.items() if s == (0, 1)))
    ax.tick_params(labelsize=7)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    ax.set_title(title or f"{env.name}: {len(sail.items)} intersections, {len(sail.halls)} "
                 f"hall segments, {len(env.landmarks)} items", fontsize=12)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, bbox_inches="tight", facecolor="white")
    plt.close(fig)
    return out


def _draw_pose_path(ax, env, cells: list[int]) -> None:
    """The walked intersections as a line, each pose as an arrow along its heading."""
    poses = env.poses_of(cells)
    xs, ys = [p.x for p in poses], [-p.y for p in poses]
    ax.plot(xs, ys, color=PATH_COLOUR, linewidth=2.5, zorder=5, label="planned path")
    for pose in poses:
        dx, dy = env.sail.steps[pose.heading]
        ax.annotate("", xy=(pose.x + 0.28 * dx, -pose.y - 0.28 * dy), xytext=(pose.x, -pose.y),
                    zorder=5.5, arrowprops=dict(arrowstyle="-|>", color=PATH_COLOUR,
                                                mutation_scale=14))
    ax.plot(xs[0], ys[0], marker="o", markersize=12, color="#2e7d32", markeredgecolor="white",
            zorder=7, linestyle="none", label="start")
    ax.plot(xs[-1], ys[-1], marker="*", markersize=16, color="#c62828", markeredgecolor="white",
            zorder=7, linestyle="none", label="end")
