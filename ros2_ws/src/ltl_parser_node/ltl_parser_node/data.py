"""The RSS 2020 paper's data format: landmarks.json, train.tsv, paths.json.

One city folder holds the landmark list, the (instruction, trajectory) pairs of the weakly
supervised setting (no formulas), and the trajectories annotators were shown. Malformed TSV lines
are counted and reported, never fatal; a missing or unreadable file is a clear ``ValueError``.
"""
from __future__ import annotations

import json
import logging
import random
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger(__name__)

TSV_COLUMNS = ("map_name", "utterance", "trajectory", "path_names", "path_idxs")
"""Header of train.tsv. ``path_names`` holds the landmark ids, ``path_idxs`` the picture name."""

DEV_FRACTION = 0.2
DEV_SEED = 0
"""The fixed development split every trainer and ``ltl-eval --split dev`` use."""

_REPORTED_PROBLEMS = 5


@dataclass(frozen=True)
class Example:
    """One instruction with the trajectory it describes (landmark ids in visiting order)."""

    utterance: str
    trajectory: tuple[int, ...]
    alt_trajectory: tuple[int, ...] | None
    path_key: str


@dataclass
class CityData:
    """A city's landmarks and examples, with the number of TSV lines that could not be used."""

    city: str
    map_name: str
    landmarks: list[dict]
    examples: list[Example]
    malformed: int
    landmarks_path: Path
    problems: list[str] = field(default_factory=list)

    @property
    def names_by_id(self) -> dict[int, str]:
        """Landmark id -> landmark name."""
        return {int(lm["id"]): str(lm["name"]) for lm in self.landmarks}

    def landmark_names(self, ids: tuple[int, ...]) -> list[str]:
        """The names of a trajectory's landmark ids, in order."""
        names = self.names_by_id
        return [names[i] for i in ids]


def _read_json(path: Path, what: str) -> object:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"cannot read {what} {path}: {exc.strerror or exc}") from exc
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} {path} is not valid JSON: {exc}") from exc


def load_landmarks(path: Path) -> tuple[str, str, list[dict]]:
    """Read landmarks.json -> (city, map_name, landmarks) with unique integer ids."""
    payload = _read_json(path, "landmarks file")
    if not isinstance(payload, dict) or not isinstance(payload.get("landmarks"), list):
        raise ValueError(f"landmarks file {path} must be an object with a 'landmarks' list")
    landmarks: list[dict] = []
    for i, entry in enumerate(payload["landmarks"]):
        try:
            landmarks.append({"id": int(entry["id"]), "name": str(entry["name"]),
                              "lat": float(entry["lat"]), "lon": float(entry["lon"])})
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"landmarks file {path}: entry {i} needs id, name, lat, lon "
                             f"({exc!r})") from exc
    ids = [lm["id"] for lm in landmarks]
    if len(set(ids)) != len(ids):
        raise ValueError(f"landmarks file {path}: duplicate landmark ids")
    city = str(payload.get("city") or Path(path).parent.name)
    return city, str(payload.get("map_name") or city), landmarks


def load_paths(path: Path) -> dict[str, dict]:
    """Read paths.json -> {picture name: {"start", "end", "path", "alt_path"}}."""
    payload = _read_json(path, "paths file")
    if not isinstance(payload, dict):
        raise ValueError(f"paths file {path} must be an object keyed by picture name")
    return payload


def _ids(text: str) -> tuple[int, ...]:
    ids = tuple(int(tok) for tok in text.split("|"))
    if not ids:
        raise ValueError("empty trajectory")
    return ids


def _parse_row(fields: list[str], names: dict[int, str], paths: dict[str, dict]) -> Example:
    """One TSV row (already split into the header's columns) -> Example; ValueError if unusable."""
    row = dict(zip(TSV_COLUMNS, fields))
    utterance = row["utterance"].strip()
    if not utterance:
        raise ValueError("empty utterance")
    try:
        ids = _ids(row["path_names"].strip())
    except ValueError:
        raise ValueError(f"landmark ids {row['path_names']!r} are not '|'-separated integers")
    unknown = [i for i in ids if i not in names]
    if unknown:
        raise ValueError(f"unknown landmark ids {unknown}")
    if [names[i] for i in ids] != [n.strip() for n in row["trajectory"].split("|")]:
        raise ValueError(f"trajectory names {row['trajectory']!r} do not match ids {list(ids)}")
    path_key = row["path_idxs"].strip()
    if not path_key:
        raise ValueError("empty path key")
    return Example(utterance, ids, _alt_trajectory(paths.get(path_key), ids, names), path_key)


def _alt_trajectory(entry: object, ids: tuple[int, ...],
                    names: dict[int, str]) -> tuple[int, ...] | None:
    """The alternative path of paths.json, when its entry describes this very trajectory."""
    if not isinstance(entry, dict):
        return None
    try:
        path = tuple(int(i) for i in entry.get("path", ()))
        alt = tuple(int(i) for i in entry.get("alt_path") or ())
    except (TypeError, ValueError):
        return None
    if path != ids or not alt or any(i not in names for i in alt):
        return None
    return alt


def load_city(landmarks: Path, tsv: Path, paths: Path | None = None) -> CityData:
    """Load a city: landmarks.json, train.tsv, and paths.json (next to the TSV by default)."""
    landmarks, tsv = Path(landmarks), Path(tsv)
    city, map_name, landmark_list = load_landmarks(landmarks)
    if paths is None and (tsv.parent / "paths.json").is_file():
        paths = tsv.parent / "paths.json"
    path_table = load_paths(Path(paths)) if paths is not None else {}
    names = {lm["id"]: lm["name"] for lm in landmark_list}
    try:
        lines = tsv.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ValueError(f"cannot read TSV {tsv}: {exc.strerror or exc}") from exc
    if not lines or tuple(h.strip() for h in lines[0].split("\t")) != TSV_COLUMNS:
        raise ValueError(f"TSV {tsv} must start with the header {' '.join(TSV_COLUMNS)!r}")
    examples: list[Example] = []
    problems: list[str] = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t")
        try:
            if len(fields) != len(TSV_COLUMNS):
                raise ValueError(f"{len(fields)} columns instead of {len(TSV_COLUMNS)}")
            examples.append(_parse_row(fields, names, path_table))
        except ValueError as exc:
            problems.append(f"{tsv}:{number}: {exc}")
    warn_skipped(tsv, problems, "line")
    return CityData(city, map_name, landmark_list, examples, len(problems), landmarks, problems)


def warn_skipped(path: Path, problems: list[str], what: str) -> None:
    """Log the malformed parts of a file that were skipped: how many, and the first few."""
    if problems:
        log.warning("%s: skipped %d malformed %s(s): %s%s", path, len(problems), what,
                    "; ".join(problems[:_REPORTED_PROBLEMS]),
                    " ..." if len(problems) > _REPORTED_PROBLEMS else "")


def load_city_dir(directory: Path) -> CityData:
    """Load a city folder holding landmarks.json, train.tsv and (optionally) paths.json."""
    directory = Path(directory)
    return load_city(directory / "landmarks.json", directory / "train.tsv")


def split_by_trajectory(examples: list[Example], dev_fraction: float = DEV_FRACTION,
                        seed: int = DEV_SEED) -> tuple[list[Example], list[Example]]:
    """Split into (train, dev) by trajectory (path_key), never by row; deterministic in seed.

    The dev part gets round(dev_fraction * #trajectories) trajectories (at least one when the
    fraction is positive and there are two or more, never all of them); both parts keep the
    input order.
    """
    if not 0.0 <= dev_fraction < 1.0:
        raise ValueError(f"dev_fraction must be in [0, 1), got {dev_fraction}")
    keys = sorted({ex.path_key for ex in examples})
    random.Random(seed).shuffle(keys)
    n_dev = min(round(dev_fraction * len(keys)), len(keys) - 1)
    if dev_fraction > 0 and len(keys) >= 2:
        n_dev = max(n_dev, 1)
    dev_keys = set(keys[:n_dev])
    train = [ex for ex in examples if ex.path_key not in dev_keys]
    dev = [ex for ex in examples if ex.path_key in dev_keys]
    return train, dev
