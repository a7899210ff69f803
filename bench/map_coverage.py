"""How many of the paper's training trajectories our cell graphs can fly exactly.

    .venv/bin/python bench/map_coverage.py [--cell-size M] [--padding M] [--seeds 0,1,2]

A trajectory of train.tsv lists every landmark it passes, in order. It is realisable in our
graph when, for each consecutive pair, a cell path joins the two landmark cells without entering
any other landmark's cell (osm_map_server.trajectories.landmark_route with avoid_others). The
figure is the share of distinct trajectories (path_N.png) that are realisable, per city, for
each map seed.
"""
from __future__ import annotations

import argparse
import statistics

from ltl_parser_node.data import load_city_dir

from osm_map_server.environment import data_root, load_environment
from osm_map_server.trajectories import landmark_route

CITIES = ("austin", "ann-arbor", "atlanta", "baltimore", "berkeley", "boston", "cambridge",
          "new-haven", "philadelphia", "providence")


def realisable(env, trajectory: tuple[int, ...]) -> bool:
    try:
        landmark_route(env, [str(i) for i in trajectory], avoid_others=True)
    except ValueError:
        return False
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cell-size", type=float, help="mean cell side, metres (registry default)")
    ap.add_argument("--padding", type=float, help="bounding box padding, metres")
    ap.add_argument("--seeds", default="0,1,2", help="map seeds to try, comma-separated")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"{'city':<14}{'cells':>6}{'trajectories':>13}  " + "".join(
        f"{'seed ' + str(s):>9}" for s in seeds) + f"{'mean':>8}")
    totals = {s: [0, 0] for s in seeds}
    for city in CITIES:
        data = load_city_dir(data_root() / "rss2020-osm" / city)
        trajectories = {e.path_key: e.trajectory for e in data.examples}
        shares = []
        for seed in seeds:
            env = load_environment(city, seed=seed, cell_size=args.cell_size,
                                   padding=args.padding)
            ok = sum(realisable(env, t) for t in trajectories.values())
            totals[seed][0] += ok
            totals[seed][1] += len(trajectories)
            shares.append(ok / len(trajectories))
        print(f"{city:<14}{len(env.graph):>6}{len(trajectories):>13}  "
              + "".join(f"{100 * s:>8.1f}%" for s in shares)
              + f"{100 * statistics.mean(shares):>7.1f}%")
    print(f"{'all':<14}{'':>6}{totals[seeds[0]][1]:>13}  " + "".join(
        f"{100 * ok / n:>8.1f}%" for ok, n in totals.values()))


if __name__ == "__main__":
    main()
