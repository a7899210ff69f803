"""WGS84 <-> local ENU against pymap3d, the reference: better than 0.1 m over 2 km."""
from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from osm_map_server.geodesy import LocalFrame

ORIGINS = [(60.1716, 24.9443, 0.0), (42.3709, -71.1193, 30.0), (30.3868, -97.7288, 200.0),
           (-33.8688, 151.2093, 10.0), (78.2232, 15.6267, 0.0)]


def _points_within(radius_m: float, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angle, dist = rng.uniform(0, 2 * math.pi, count), radius_m * np.sqrt(rng.uniform(0, 1, count))
    return np.column_stack([dist * np.cos(angle), dist * np.sin(angle),
                            rng.uniform(-50, 150, count)])


@pytest.mark.parametrize("origin", ORIGINS)
def test_enu_matches_pymap3d_over_two_kilometres(origin) -> None:
    frame = LocalFrame(*origin)
    for east, north, up in _points_within(2000.0, 200, seed=1):
        lat, lon, alt = pymap3d.enu2geodetic(east, north, up, *origin)
        ours = frame.to_enu(lat, lon, alt)
        assert math.dist(ours, (east, north, up)) < 0.1
        back = frame.to_geodetic(east, north, up)
        ref = pymap3d.enu2geodetic(east, north, up, *origin)
        assert math.dist(frame.to_enu(*back), frame.to_enu(*ref)) < 0.1


def test_round_trip_is_exact_to_a_millimetre() -> None:
    frame = LocalFrame(60.1716, 24.9443)
    for east, north, up in _points_within(2000.0, 100, seed=2):
        assert math.dist(frame.to_enu(*frame.to_geodetic(east, north, up)),
                         (east, north, up)) < 1e-3


def test_vectorised_conversion_agrees() -> None:
    frame = LocalFrame(42.3709, -71.1193, 0.0)
    pts = [frame.to_geodetic(e, n) for e, n, _ in _points_within(1500.0, 50, seed=3)]
    lat, lon = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    many = frame.to_enu_many(lat, lon)
    one = np.array([frame.to_enu(la, lo)[:2] for la, lo in zip(lat, lon)])
    assert np.abs(many - one).max() < 1e-6
