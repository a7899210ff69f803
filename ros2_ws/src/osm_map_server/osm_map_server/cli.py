"""`osm-map`: look at, draw and sample environments from the command line.

    osm-map info --env helsinki [--json]
    osm-map info --env map.osm --center 60.17,24.94 --radius 300
    osm-map render --env boston --out boston.png --path "Harvard,Elm Yard"
    osm-map simulate --env helsinki --n 500 --seed 1 --out trajectories.jsonl
    osm-map info --env sail-grid; osm-map render --env sail-grid --out grid.png
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import networkx as nx

from osm_map_server.environment import Environment, MapError, load_environment, parse_center
from osm_map_server.sail import SailEnvironment, format_sail_summary, sail_summary
from osm_map_server.trajectories import landmark_route, simulate


def _center(text: str) -> tuple[float, float] | None:
    try:
        return parse_center(text)
    except MapError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _environment_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True,
                        help="registry name (helsinki, boston, ...), .osm/.osm.pbf file, or "
                             "landmarks.json")
    parser.add_argument("--center", type=_center, help="region centre LAT,LON")
    parser.add_argument("--radius", type=float, help="region radius / half side, metres")
    parser.add_argument("--shape", choices=("square", "circle"), help="region shape")
    parser.add_argument("--n-seeds", type=int, help="random Voronoi seed points")
    parser.add_argument("--cell-size", type=float, help="mean cell side in metres")
    parser.add_argument("--map-seed", type=int, help="random seed of the seed points")
    parser.add_argument("--registry", type=Path, help="extra registry YAML of environments")


def _load(args: argparse.Namespace) -> Environment:
    return load_environment(args.env, center=args.center, radius=args.radius, shape=args.shape,
                            n_seeds=args.n_seeds, cell_size=args.cell_size, seed=args.map_seed,
                            registry=args.registry)


def summary(env: Environment) -> dict:
    """What `info` reports: landmarks, counts, bounds, origin."""
    if isinstance(env, SailEnvironment):
        return sail_summary(env)
    south, west, north, east = env.bounds
    lengths = [d for _, _, d in env.graph.edges(data="length")]
    return {
        "name": env.name, "origin": {"lat": env.origin[0], "lon": env.origin[1]},
        "bounds": {"south": south, "west": west, "north": north, "east": east},
        "cells": env.graph.number_of_nodes(), "edges": env.graph.number_of_edges(),
        "mean_edge_m": sum(lengths) / len(lengths), "home_cell": env.home_cell,
        "connected": nx.is_connected(env.graph), "source": env.source,
        "landmarks": [{"name": lm.name, "proposition": lm.proposition, "lat": lm.lat,
                       "lon": lm.lon, "cell": lm.cell, "aliases": list(lm.aliases),
                       "source_id": lm.source_id} for lm in env.landmarks],
    }


def _info(args: argparse.Namespace) -> None:
    info = summary(_load(args))
    if args.json:
        print(json.dumps(info, indent=1, ensure_ascii=False))
        return
    if info.get("kind") == "sail":
        print(format_sail_summary(info))
        return
    b = info["bounds"]
    print(f"{info['name']}: {info['cells']} cells, {info['edges']} edges (mean "
          f"{info['mean_edge_m']:.1f} m), home cell {info['home_cell']}\n"
          f"origin {info['origin']['lat']:.6f}, {info['origin']['lon']:.6f}; bounds "
          f"S {b['south']:.6f} W {b['west']:.6f} N {b['north']:.6f} E {b['east']:.6f}\n"
          f"{len(info['landmarks'])} landmarks:")
    for lm in info["landmarks"]:
        alias = f"  (also {', '.join(lm['aliases'])})" if lm["aliases"] else ""
        print(f"  cell {lm['cell']:>4}  {lm['lat']:.6f}, {lm['lon']:.6f}  "
              f"{lm['proposition']:<40} {lm['name']}{alias}")


def _route(env: Environment, stops: list[str]) -> list[int]:
    """The route through the stops that passes no other landmark, else the shortest one."""
    try:
        return landmark_route(env, stops, avoid_others=True)
    except ValueError:
        return landmark_route(env, stops, avoid_others=False)


def _render(args: argparse.Namespace) -> None:
    from osm_map_server.render import render_map, render_sail  # matplotlib only when drawing
    env = _load(args)
    if isinstance(env, SailEnvironment):
        if args.path:
            raise MapError("--path routes through OSM landmarks; a SAIL map is drawn without it")
        print(render_sail(env, args.out))
        return
    stops = [s.strip() for s in args.path.split(",")] if args.path else []
    cells = _route(env, stops) if stops else None
    title = f"{env.name}: " + " → ".join(env.landmark(s).name for s in stops) if stops else None
    print(render_map(env, args.out, path_cells=cells, title=title))


def _simulate(args: argparse.Namespace) -> None:
    env = _load(args)
    trajectories = simulate(env, args.n, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w") as out:
        for t in trajectories:
            length = nx.path_weight(env.graph, t.cells, "length")
            out.write(json.dumps({"env": env.name, **asdict(t), "length_m": round(length, 2)},
                                 ensure_ascii=False) + "\n")
    covered = {name for t in trajectories for name in t.landmarks}
    print(f"{args.out}: {len(trajectories)} trajectories, {len(covered)}/{len(env.landmarks)} "
          f"landmarks passed")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="osm-map", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    info = commands.add_parser("info", help="landmarks, cell and edge counts, bounds, origin")
    _environment_arguments(info)
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(run=_info)
    render = commands.add_parser("render", help="draw the map (and a path) to a PNG")
    _environment_arguments(render)
    render.add_argument("--out", type=Path, required=True, help="PNG file to write")
    render.add_argument("--path", help="landmarks to route through, comma-separated")
    render.set_defaults(run=_render)
    sim = commands.add_parser("simulate", help="sample trajectories (paper Algorithm 2)")
    _environment_arguments(sim)
    sim.add_argument("--n", type=int, default=100, help="number of trajectories")
    sim.add_argument("--seed", type=int, default=0, help="random seed of the sampling")
    sim.add_argument("--out", type=Path, required=True, help="JSON lines file to write")
    sim.set_defaults(run=_simulate)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.run(args)
    except (MapError, KeyError, ValueError) as err:
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"osm-map: error: {message}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
