"""Reading OpenStreetMap files (.osm XML, .osm.pbf) and picking salient landmarks from tags.

One pass with pyosmium collects the named, tagged features (nodes, and ways as the centroid of
their outline; relations are not read) that
could be landmarks and the way geometries (buildings, streets, railways, water, parks) that a
map picture draws. Salience is scored from tags alone, so the same file always yields the same
landmarks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import osmium
import shapely
from osm_map_server.propositions import slug

from osm_map_server.geodesy import LocalFrame

# Tags kept on a feature: what salience scoring and naming need, nothing else.
_KEPT_TAGS = ("name", "name:en", "int_name", "tourism", "historic", "amenity", "railway",
              "station", "building", "wikidata", "wikipedia")
# Amenities a visitor would name as a place to fly to (not shops, cafés, cash machines).
NOTABLE_AMENITIES = frozenset({
    "theatre", "library", "arts_centre", "place_of_worship", "university", "college",
    "townhall", "concert_hall", "cinema", "courthouse", "museum", "planetarium", "stadium"})
MAJOR_TOURISM = frozenset({"museum", "attraction", "gallery", "zoo", "theme_park", "aquarium"})
MINOR_TOURISM = frozenset({"artwork", "viewpoint"})
NOTABLE_BUILDINGS = frozenset({"train_station", "university", "church", "cathedral", "public",
                               "civic", "museum", "government", "stadium"})


@dataclass(frozen=True)
class Feature:
    """A named OSM object reduced to a point (a node, or the centroid of an area)."""

    osm_id: str  # "node/123", "way/45" or "relation/6"
    lat: float
    lon: float
    tags: dict[str, str] = field(hash=False, compare=False)

    @property
    def display_name(self) -> str:
        """English name when the map has one, else the local name."""
        return self.tags.get("name:en") or self.tags["name"]

    @property
    def aliases(self) -> tuple[str, ...]:
        others = (self.tags.get("name"), self.tags.get("int_name"))
        return tuple(dict.fromkeys(a for a in others if a and a != self.display_name))


@dataclass(frozen=True)
class Way:
    """A line or closed outline to draw: kind is building, highway, railway, water or park."""

    kind: str
    latlon: tuple[tuple[float, float], ...]
    major: bool = False  # a main street (drawn wider)


@dataclass
class OsmExtract:
    features: list[Feature]
    ways: list[Way]


class OsmReadError(RuntimeError):
    """The file is missing, not OSM, or corrupt."""


def _way_kind(tags: osmium.osm.TagList) -> str | None:
    if "building" in tags:
        return "building"
    if "highway" in tags:
        return "highway"
    if "railway" in tags and tags.get("railway") in ("rail", "tram", "light_rail", "subway"):
        return "railway"
    if tags.get("natural") == "water" or "waterway" in tags:
        return "water"
    if tags.get("leisure") in ("park", "garden") or tags.get("landuse") in ("grass", "forest"):
        return "park"
    return None


_MAJOR_HIGHWAYS = frozenset({"motorway", "trunk", "primary", "secondary", "tertiary"})


def _in_bounds(lat: float, lon: float, bounds: tuple[float, float, float, float]) -> bool:
    south, west, north, east = bounds
    return south <= lat <= north and west <= lon <= east


def _outline_centroid(latlon: tuple[tuple[float, float], ...]) -> tuple[float, float]:
    """Centroid of a closed outline (planar in degrees: fine over a building), else the mean."""
    if len(latlon) >= 4 and latlon[0] == latlon[-1]:
        c = shapely.Polygon([(lon, lat) for lat, lon in latlon]).centroid
        if not c.is_empty:
            return c.y, c.x
    lats, lons = zip(*latlon)
    return sum(lats) / len(lats), sum(lons) / len(lons)


@lru_cache(maxsize=4)
def read_osm(path: str, bounds: tuple[float, float, float, float]) -> OsmExtract:
    """Named features and drawable ways of an OSM file inside (south, west, north, east)."""
    if not Path(path).is_file():
        raise OsmReadError(f"OSM file {path} does not exist")
    features: list[Feature] = []
    ways: list[Way] = []
    try:  # with_areas() would need a sorted file, which hand-made XML often is not
        processor = (osmium.FileProcessor(path, osmium.osm.NODE | osmium.osm.WAY)
                     .with_locations().with_filter(osmium.filter.EmptyTagFilter()))
        for obj in processor:
            tags = obj.tags
            if obj.is_node():
                point = (obj.location.lat, obj.location.lon)
            else:
                coords = tuple((n.lat, n.lon) for n in obj.nodes if n.location.valid())
                if not coords or not any(_in_bounds(la, lo, bounds) for la, lo in coords):
                    continue
                kind = _way_kind(tags)
                if kind is not None and len(coords) >= 2:
                    ways.append(Way(kind, coords, tags.get("highway") in _MAJOR_HIGHWAYS))
                point = _outline_centroid(coords)
            if "name" in tags and _in_bounds(*point, bounds):
                kept = {k: tags.get(k) for k in _KEPT_TAGS if k in tags}
                kind_name = "node" if obj.is_node() else "way"
                features.append(Feature(f"{kind_name}/{obj.id}", *point, kept))
    except RuntimeError as err:  # pyosmium reports unreadable and corrupt input this way
        raise OsmReadError(f"cannot read OSM file {path}: {err}") from None
    return OsmExtract(features, ways)


def salience(tags: dict[str, str]) -> int:
    """How strongly the tags mark a place people name: 0 = not a landmark candidate."""
    railway_station = (tags.get("railway") == "station" and tags.get("station") != "subway")
    score = max(
        4 if railway_station or tags.get("building") == "train_station" else 0,
        4 if tags.get("tourism") in MAJOR_TOURISM else 0,
        2 if tags.get("tourism") in MINOR_TOURISM else 0,
        3 if "historic" in tags else 0,
        3 if tags.get("amenity") in NOTABLE_AMENITIES else 0,
        2 if tags.get("building") in NOTABLE_BUILDINGS else 0,
        1 if tags.get("building") not in (None, "no") else 0,  # a named building
    )
    if score and ("wikidata" in tags or "wikipedia" in tags):
        score += 2
    return score


def pick_landmarks(features: list[Feature], frame: LocalFrame, region: shapely.Polygon,
                   max_count: int, min_separation: float) -> list[Feature]:
    """The most salient distinct named features inside the region, deterministically.

    Ranked by salience, then nearness to the frame origin, then OSM id; a feature is skipped
    when its name or wikidata item was already taken (one place mapped as node and building)
    or when it lies within min_separation metres of a better one (it would share a cell).
    """
    ranked = []
    for feature in _share_english_names(features):
        score = salience(feature.tags)
        east, north, _ = frame.to_enu(feature.lat, feature.lon)
        if score and region.contains(shapely.Point(east, north)):
            ranked.append((-score, east * east + north * north, feature.osm_id, feature,
                           (east, north)))
    ranked.sort(key=lambda r: r[:3])
    chosen: list[tuple[Feature, tuple[float, float]]] = []
    seen: set[str] = set()
    for *_, feature, xy in ranked:
        keys = {slug(feature.display_name)} | ({feature.tags["wikidata"]}
                                               if "wikidata" in feature.tags else set())
        if not slug(feature.display_name) or keys & seen:
            continue
        if any(math.dist(xy, other) < min_separation for _, other in chosen):
            continue
        chosen.append((feature, xy))
        seen |= keys
        if len(chosen) == max_count:
            break
    return [feature for feature, _ in chosen]


def _share_english_names(features: list[Feature]) -> list[Feature]:
    """Give every feature of a wikidata item the English name any of them has (a place is often
    mapped twice, as a node and as its building, with name:en on only one)."""
    english = {f.tags["wikidata"]: f.tags["name:en"] for f in features
               if "wikidata" in f.tags and "name:en" in f.tags}
    return [Feature(f.osm_id, f.lat, f.lon, {**f.tags, "name:en": english[f.tags["wikidata"]]})
            if "name:en" not in f.tags and f.tags.get("wikidata") in english else f
            for f in features]
