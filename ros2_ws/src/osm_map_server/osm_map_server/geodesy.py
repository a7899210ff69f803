"""WGS84 <-> local East-North-Up frame: the one home of coordinate conversion.

Exact conversion through Earth-centred Earth-fixed (ECEF) coordinates, so that it stays accurate
(far below a centimetre) over the few kilometres an environment spans, unlike a flat-earth
approximation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_A = 6378137.0  # WGS84 semi-major axis, metres
_F = 1.0 / 298.257223563  # WGS84 flattening
_E2 = _F * (2.0 - _F)  # first eccentricity squared


def geodetic_to_ecef(lat: float, lon: float, alt: float = 0.0) -> np.ndarray:
    """WGS84 latitude/longitude in degrees and height in metres to ECEF metres."""
    phi, lam = math.radians(lat), math.radians(lon)
    n = _A / math.sqrt(1.0 - _E2 * math.sin(phi) ** 2)
    return np.array([
        (n + alt) * math.cos(phi) * math.cos(lam),
        (n + alt) * math.cos(phi) * math.sin(lam),
        (n * (1.0 - _E2) + alt) * math.sin(phi),
    ])


def ecef_to_geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """ECEF metres to WGS84 (lat, lon, alt); Bowring's start then Newton steps to convergence."""
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - _E2))
    alt = 0.0
    for _ in range(10):
        n = _A / math.sqrt(1.0 - _E2 * math.sin(lat) ** 2)
        alt = p / math.cos(lat) - n
        new_lat = math.atan2(z, p * (1.0 - _E2 * n / (n + alt)))
        if abs(new_lat - lat) < 1e-13:
            lat = new_lat
            break
        lat = new_lat
    return math.degrees(lat), math.degrees(lon), alt


@dataclass(frozen=True)
class LocalFrame:
    """A local ENU tangent frame about an origin; x east, y north, z up, in metres."""

    lat0: float
    lon0: float
    alt0: float = 0.0

    def _rotation(self) -> np.ndarray:
        phi, lam = math.radians(self.lat0), math.radians(self.lon0)
        return np.array([
            [-math.sin(lam), math.cos(lam), 0.0],
            [-math.sin(phi) * math.cos(lam), -math.sin(phi) * math.sin(lam), math.cos(phi)],
            [math.cos(phi) * math.cos(lam), math.cos(phi) * math.sin(lam), math.sin(phi)],
        ])

    def to_enu(self, lat: float, lon: float, alt: float = 0.0) -> tuple[float, float, float]:
        """Geodetic degrees and metres to (east, north, up) metres about the origin."""
        d = geodetic_to_ecef(lat, lon, alt) - geodetic_to_ecef(self.lat0, self.lon0, self.alt0)
        e, n, u = self._rotation() @ d
        return float(e), float(n), float(u)

    def to_enu_many(self, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        """Vectorised to_enu at zero height: (N, 2) east, north metres for N points."""
        phi, lam = np.radians(np.asarray(lat, float)), np.radians(np.asarray(lon, float))
        n = _A / np.sqrt(1.0 - _E2 * np.sin(phi) ** 2)
        ecef = np.stack([n * np.cos(phi) * np.cos(lam), n * np.cos(phi) * np.sin(lam),
                         n * (1.0 - _E2) * np.sin(phi)], axis=-1)
        d = ecef - geodetic_to_ecef(self.lat0, self.lon0, self.alt0)
        return (d @ self._rotation().T)[..., :2]

    def to_geodetic(self, east: float, north: float, up: float = 0.0) -> tuple[float, float, float]:
        """(east, north, up) metres about the origin to geodetic (lat, lon, alt)."""
        ecef = geodetic_to_ecef(self.lat0, self.lon0, self.alt0) + self._rotation().T @ np.array(
            [east, north, up])
        return ecef_to_geodetic(*ecef)
