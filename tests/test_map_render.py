"""render_map, as the CLI and the bringup call it: a map with OSM ways, cells, landmarks,
a planned path and a flown track, written as a real PNG."""
from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np

from osm_map_server.environment import load_environment
from osm_map_server.render import PATH_COLOUR, TRACK_COLOUR, render_map
from osm_map_server.trajectories import landmark_route
from ros_graph import shared_data


def _has_colour(image: np.ndarray, hex_colour: str, at_least: int = 200) -> bool:
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)]) / 255
    return int((np.abs(image[..., :3] - rgb).max(axis=-1) < 0.02).sum()) >= at_least


def test_map_with_path_and_track(tmp_path) -> None:
    env = load_environment("helsinki")
    cells = landmark_route(env, ["Ateneum", "Finnish National Theatre"])
    track = [env.frame.to_geodetic(*env.graph.nodes[c]["enu"])[:2] for c in cells]
    out = render_map(env, tmp_path / "sub" / "flight.png", path_cells=cells,
                     track_latlon=track, title="a flight")
    image = mpimg.imread(out)
    assert image.shape[0] > 800 and image.shape[1] > 800
    assert _has_colour(image, PATH_COLOUR) and _has_colour(image, TRACK_COLOUR)


def test_paper_city_without_osm_ways(tmp_path) -> None:
    shared_data("rss2020-osm", "new-haven", "landmarks.json")
    env = load_environment("new-haven")
    assert env.source is None
    image = mpimg.imread(render_map(env, tmp_path / "new-haven.png"))
    assert image[..., :3].std() > 0.05  # not a blank page
    assert not _has_colour(image, PATH_COLOUR)
