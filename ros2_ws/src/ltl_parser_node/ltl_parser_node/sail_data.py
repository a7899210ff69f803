"""The SAIL instruction files (``grid.settrc``, ``jelly.settrc``, ``l.settrc``; Chen and Mooney
2011's cleaned corpus) as pose trajectories.

A file is blocks separated by blank lines. A block is a paragraph: its id line
(``Cleaned-EMWC_Grid0_1_2_Dirs_1``), a header ``y=1<TAB>map=grid<TAB>x=2`` (the numbered start
position ``y`` and end position ``x``), then one line pair per sentence: the sentence, and the
follower's actions with the pose each starts from, then the end pose::

    turn right at the bench into the yellow tiled hall
    FORWARD(1,6,90);FORWARD(2,6,90);RIGHT(3,6,90);(3, 6, 180)

Every action is replayed on the map: a block whose lines do not parse, whose actions do not
chain (an action starting elsewhere than the previous one ended, a FORWARD through a wall, an
end pose the actions do not reach) or that ends early is malformed; malformed blocks are skipped,
counted and reported with their line, never fatal. An unreadable file, or one with no usable
block, is a ValueError.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from ltl_parser_node.data import warn_skipped
from osm_map_server.sail import Pose, SailEnvironment, SailMap

MAP_NAMES = ("grid", "jelly", "l")
"""The three maps; the protocol (Chen and Mooney 2011) trains on two and tests on the third."""
_ACTION = re.compile(r"^(FORWARD|LEFT|RIGHT)\((-?\d+),(-?\d+),(\d+)\)$")
_END = re.compile(r"^\((-?\d+), *(-?\d+), *(\d+)\)$")


@dataclass(frozen=True)
class Instruction:
    """One sentence and the follower's path: the poses from its start to its end (one more than
    the actions) and the actions between them."""

    text: str
    poses: tuple[Pose, ...]
    actions: tuple[str, ...]

    @property
    def start(self) -> Pose:
        return self.poses[0]

    @property
    def end(self) -> Pose:
        return self.poses[-1]


@dataclass(frozen=True)
class Paragraph:
    """A block: its id, the numbered start and end positions of its header, its sentences."""

    id: str
    map_name: str
    start_position: int
    end_position: int
    sentences: tuple[Instruction, ...]
    line: int  # where the block starts in its file, 1-based

    @property
    def start(self) -> Pose:
        return self.sentences[0].start

    @property
    def end(self) -> Pose:
        return self.sentences[-1].end

    @property
    def text(self) -> str:
        return " ".join(s.text for s in self.sentences)


@dataclass
class SailData:
    """One map's paragraphs, with the blocks that could not be used."""

    map_name: str
    path: Path
    paragraphs: list[Paragraph]
    malformed: int
    problems: list[str] = field(default_factory=list)

    @property
    def instructions(self) -> list[Instruction]:
        return [s for p in self.paragraphs for s in p.sentences]


class BlockError(ValueError):
    """One malformed block; the message names the line."""


def read_settrc(path: str | Path, sail: SailMap, map_name: str) -> SailData:
    """Read one .settrc file against its map. Raises ValueError if the file cannot be read or
    holds no usable block; malformed blocks are skipped and counted."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read SAIL instructions {path}: {exc}") from exc
    paragraphs: list[Paragraph] = []
    problems: list[str] = []
    for first_line, lines in _blocks(text.splitlines()):
        try:
            paragraphs.append(_paragraph(lines, first_line, sail, map_name))
        except BlockError as exc:
            problems.append(f"{path}:{exc}")
    warn_skipped(path, problems, "block")
    if not paragraphs:
        raise ValueError(f"{path}: no usable instruction block"
                         + (f" ({len(problems)} malformed, first: {problems[0]})"
                            if problems else " (the file is empty)"))
    return SailData(map_name, path, paragraphs, len(problems), problems)


def _blocks(lines: list[str]) -> list[tuple[int, list[str]]]:
    """Runs of non-blank lines, each with the 1-based number of its first line."""
    blocks: list[tuple[int, list[str]]] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        if number == 1 or not lines[number - 2].strip():
            blocks.append((number, []))
        blocks[-1][1].append(line.rstrip("\r\n"))
    return blocks


def _paragraph(lines: list[str], first: int, sail: SailMap, map_name: str) -> Paragraph:
    block_id = lines[0].strip()
    if len(lines) < 4:
        raise BlockError(f"{first}: block {block_id!r} has {len(lines)} line(s); a block is an "
                         "id, a header and at least one sentence with its action trace")
    if len(lines) % 2:
        raise BlockError(f"{first + len(lines) - 1}: block {block_id!r} ends with a sentence "
                         "that has no action trace (truncated?)")
    start_position, end_position = _header(lines[1], first + 1, map_name)
    sentences = []
    for i in range(2, len(lines), 2):
        text = lines[i].strip()
        if not text or _END.match(text.split(";")[-1].strip()):
            raise BlockError(f"{first + i}: expected a sentence, found {lines[i]!r}")
        poses, actions = _trace(lines[i + 1], first + i + 1, sail)
        sentences.append(Instruction(text, poses, actions))
    return Paragraph(block_id, map_name, start_position, end_position, tuple(sentences), first)


def _header(line: str, number: int, map_name: str) -> tuple[int, int]:
    fields = dict(part.split("=", 1) for part in line.split() if "=" in part)
    try:
        start, end = int(fields["y"]), int(fields["x"])
    except (KeyError, ValueError):
        raise BlockError(f"{number}: header {line!r} is not 'y=START map=NAME x=END'") from None
    if fields.get("map", "").lower() != map_name:
        raise BlockError(f"{number}: header names map {fields.get('map')!r}, this file is "
                         f"{map_name!r}")
    return start, end


def _trace(line: str, number: int, sail: SailMap) -> tuple[tuple[Pose, ...], tuple[str, ...]]:
    """Replay one action trace: ACTION(x,y,heading);...;(x, y, heading)."""
    parts = [p.strip() for p in line.strip().split(";")]
    end_match = _END.match(parts[-1])
    if not end_match:
        raise BlockError(f"{number}: action trace {line!r} does not end with the end pose "
                         "'(x, y, heading)'")
    end = Pose(*map(int, end_match.groups()))
    poses: list[Pose] = []
    actions: list[str] = []
    for part in parts[:-1]:
        match = _ACTION.match(part)
        if not match:
            raise BlockError(f"{number}: {part!r} is not ACTION(x,y,heading) with ACTION one of "
                             "FORWARD, LEFT, RIGHT")
        action, pose = match.group(1), Pose(*map(int, match.groups()[1:]))
        if poses and pose != poses[-1]:
            raise BlockError(f"{number}: {part} starts at {tuple(pose)}, the previous action "
                             f"ended at {tuple(poses[-1])}")
        _check_pose(pose, number, sail)
        after = sail.move(pose, action)
        if after is None:
            raise BlockError(f"{number}: {part} walks into a wall (no hall ahead)")
        poses[-1:] = [pose, after]
        actions.append(action)
    if not poses:
        _check_pose(end, number, sail)
        poses = [end]
    if poses[-1] != end:
        raise BlockError(f"{number}: the actions end at {tuple(poses[-1])}, the trace says "
                         f"{tuple(end)}")
    return tuple(poses), tuple(actions)


def _check_pose(pose: Pose, number: int, sail: SailMap) -> None:
    if pose.node not in sail.items or pose.heading not in sail.steps:
        raise BlockError(f"{number}: {tuple(pose)} is not a pose of map {sail.name!r}")


def load_map_data(directory: str | Path, map_name: str) -> tuple[SailEnvironment, SailData]:
    """(environment, data) of one map of a SAIL folder: map-<name>.xml and <name>.settrc."""
    from osm_map_server.sail import sail_environment
    if map_name not in MAP_NAMES:
        raise ValueError(f"unknown SAIL map {map_name!r} (one of {', '.join(MAP_NAMES)})")
    directory = Path(directory)
    env = sail_environment(f"sail-{map_name}", directory / f"map-{map_name}.xml")
    return env, read_settrc(directory / f"{map_name}.settrc", env.sail, map_name)
