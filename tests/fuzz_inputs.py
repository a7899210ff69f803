"""Hostile inputs, in one place for the fault tests and bench/fuzz_campaign.py: the messages that
once killed a node (issue 12), seeded generators of fuzzed instructions and tasks, and bad map
and model files written from good ones."""
from __future__ import annotations

import json
import random
import shutil
from pathlib import Path
from typing import Callable, Sequence

from safetensors.torch import load_file, save_file

DEEP_BRACKETS = "[" * 100_000
LONG_NUMBER = "9" * 5_000
LONE_SURROGATE = "\\ud800"  # as JSON writes it: an escape no UTF-8 text can carry

KILLERS: dict[str, str] = {
    "100,000 [": DEEP_BRACKETS,
    "100,000 nested objects": '{"a":' * 100_000,
    "5,000-digit number": LONG_NUMBER,
    "5,000-digit number in an object": '{"id": ' + LONG_NUMBER + ', "text": "x", "postfix": "x"}',
    "1e400": '{"id": "x", "cost": 1e400}',
    "NaN": "NaN",
    "lone surrogate string": f'"{LONE_SURROGATE}"',
    "lone surrogate id": f'{{"id": "{LONE_SURROGATE}", "postfix": "at_x F", "state": "done"}}',
    "not JSON": "hello",
    "empty": "",
    "2 MB": "[" + "1," * 1_000_000 + "1]",
    "wrong types": '{"id": 5, "postfix": [1], "state": {}, "stamp": "now", "schema": 1}',
    "a list": "[1, 2, 3]",
    "null": "null",
    "control characters": "\x00\x07\x1b[2J",
}
"""The payloads that broke a reader of JSON topics (any topic: each reader must survive all)."""


def instruction_killers(prefix: str) -> dict[str, str]:
    """/instruction messages that once killed the parser or echo badly, each with an id
    `prefix`-<n> it can still be answered under (where the id itself is not the bad part)."""
    return {
        f"{prefix}-1": f'{{"id": "{prefix}-1", "text": "Go to the Ateneum {LONE_SURROGATE}"}}',
        f"{prefix}-2": f'{{"id": "{prefix}-2", "text": {LONG_NUMBER}}}',
        f"{prefix}-3": f'{{"id": "{prefix}-3", "text": {DEEP_BRACKETS}',
        f"{prefix}-4": f'{{"id": "{prefix}-4", "text": "{"x" * 100_000}"}}',
        f"{prefix}-5": f'{{"id": "{prefix}-5", "text": "go", "extra": {"[" * 40}{"]" * 40}}}',
    }


ID_KILLERS = [f'{{"id": {LONG_NUMBER}, "text": "Go to the Ateneum"}}',
              f'{{"id": "{LONE_SURROGATE}", "text": "Go to the Ateneum"}}',
              f'{{"id": "{"i" * 100_000}", "text": "Go to the Ateneum"}}']
"""Instructions whose id is the bad part: answered under a default id "instr-<n>"."""


# --------------------------------------------------------------------------- fuzzing

_NOISE = ["\x00", "\u200b", "\ufeff", "\U0001f681", "\u202e", "\\", '"', "{", "}", "[", "]",
          "é", "ß", "\u4e2d", "\n", "\t", "  ", "0", "-1e309", "null", "then", "never", ","]


def fuzzed_instruction(rng: random.Random, names: Sequence[str]) -> str:
    """One /instruction message: a plausible instruction, mangled text, or a JSON envelope
    with odd fields, in proportions that exercise every branch of the reader."""
    def text() -> str:
        words = [rng.choice(names) if rng.random() < 0.3 else rng.choice(_NOISE + ["go to",
                 "fly to", "the", "avoid", "after", "and"]) for _ in range(rng.randint(0, 12))]
        return " ".join(words)

    kind = rng.randrange(8)
    if kind == 0:
        return f"Go to {rng.choice(names)}, then {rng.choice(names)}, never over " \
               f"{rng.choice(names)}"
    if kind == 1:
        return text()
    if kind == 2:
        ident = rng.choice([f"f{rng.randrange(10**6)}", rng.randrange(10**9), None, True,
                            [1], {"a": 1}, 1.5, "", "x" * rng.randint(0, 400)])
        return json.dumps({"id": ident, "text": rng.choice([text(), None, 7, [text()]])})
    if kind == 3:
        raw = json.dumps({"id": f"f{rng.randrange(10**6)}", "text": text()})
        return raw[:rng.randint(0, len(raw))]  # truncated
    if kind == 4:
        return rng.choice(list(KILLERS.values()))[:rng.choice([10, 1000, 10**7])]
    if kind == 5:  # any code point but surrogates, which no str sent over DDS can hold
        return "".join(chr(c) for c in (rng.randrange(1, 0x2FFFF) for _ in range(
            rng.randint(0, 300))) if not 0xD800 <= c <= 0xDFFF)
    if kind == 6:
        return json.dumps({"id": f"f{rng.randrange(10**6)}", "text": text()}).replace(
            "f", "\\ud83d", rng.randint(0, 2))
    return rng.choice(["", " ", "{}", "[]", "0", '"go"', "{\"text\": \"\"}", LONG_NUMBER])


def fuzzed_task(rng: random.Random, propositions: Sequence[str]) -> str:
    """One /ltl/task message: a random token string over the map's propositions, unknown
    ones, operators and junk (well formed or not), or text that is no formula at all. Never a
    NUL: a DDS string ends there, so the task would arrive cut short and differ from the
    postfix of its /ltl/result (the parser never sends one)."""
    return _fuzzed_task(rng, propositions).replace("\x00", "")


def _fuzzed_task(rng: random.Random, propositions: Sequence[str]) -> str:
    tokens = [*propositions, "at_nowhere", "F", "G", "X", "U", "&", "|", "!", "true",
              "false", "(", "at_", "AT_X", "\u00e9", "F" * 40]
    kind = rng.randrange(4)
    if kind == 0:
        return " ".join(rng.choice(tokens) for _ in range(rng.randint(0, 40)))
    if kind == 1:  # well formed: a conjunction of eventualities and avoidances
        picked = rng.sample(list(propositions), k=rng.randint(1, min(4, len(propositions))))
        out = f"{picked[0]} F"
        for p in picked[1:]:
            out += f" {p} {rng.choice(['F &', '! G &', 'F |'])}"
        return out
    if kind == 2:
        return " ".join(rng.choice(tokens) for _ in range(rng.randint(300, 3000)))
    return rng.choice(list(KILLERS.values()))[:rng.choice([10, 1000, 10**7])]


def heavy_task(propositions: Sequence[str]) -> str:
    """A search of several seconds on Helsinki: F of 8 landmarks and not all of the other 8."""
    def eventually_all(props: Sequence[str]) -> str:
        return " ".join([f"{props[0]} F", *(f"{p} F &" for p in props[1:])])
    return f"{eventually_all(propositions[:8])} {eventually_all(propositions[8:16])} ! &"


# --------------------------------------------------------------------------- bad files

def bad_landmark_lists(directory: Path) -> dict[str, Path]:
    """landmarks.json files that once gave a traceback or a hang, by what is wrong."""
    directory.mkdir(parents=True, exist_ok=True)
    good = [{"id": 0, "name": "North Hall", "lat": 42.3601, "lon": -71.0942},
            {"id": 1, "name": "South Hall", "lat": 42.3590, "lon": -71.0930}]

    def landmarks(**first: object) -> str:
        return json.dumps({"landmarks": [{**good[0], **first}, good[1]]})

    texts = {
        "nan latitude": landmarks(lat=float("nan")),
        "10**400": landmarks(lat=0).replace('"lat": 0', '"lat": 1' + "0" * 400),
        "1e400": landmarks(lat=0).replace('"lat": 0', '"lat": 1e400'),
        "latitude 95": landmarks(lat=95.0),
        "longitude 500": landmarks(lon=500.0),
        "latitude 1e300": landmarks(lat=1e300),
        "opposite sides of the world": json.dumps({"landmarks": [
            {**good[0], "lat": 40.0, "lon": -70.0}, {**good[1], "lat": -40.0, "lon": 110.0}]}),
        "across the date line": json.dumps({"landmarks": [  # 222 m apart, around the back
            {**good[0], "lat": 0.0, "lon": 179.999}, {**good[1], "lat": 0.0, "lon": -179.999}]}),
        "a name of no letters": landmarks(name="!!!"),
        "100,000 [": DEEP_BRACKETS,
        "a boolean latitude": landmarks(lat=True),
        "not UTF-8": None,
    }
    paths = {}
    for what, content in texts.items():
        path = directory / f"{what.replace(' ', '_').replace(',', '')}.json"
        if content is None:
            path.write_bytes(b'{"landmarks": "\xff\xfe"}')
        else:
            path.write_text(content)
        paths[what] = path
    loop = directory / "names_itself.json"
    loop.write_text(json.dumps({"env": str(loop), "landmarks": good}))
    paths['an "env" naming its own file'] = loop
    return paths


def bad_model_folders(good: Path, directory: Path) -> dict[str, Path]:
    """Copies of the model folder `good`, each broken in one way."""
    def edit_config(change: Callable[[dict], None]) -> Callable[[Path], None]:
        def apply(folder: Path) -> None:
            config = json.loads((folder / "config.json").read_text())
            change(config)
            (folder / "config.json").write_text(json.dumps(config))
        return apply

    def nan_weight(folder: Path) -> None:
        tensors = load_file(str(folder / "model.safetensors"))
        name = sorted(tensors)[0]
        tensors[name] = tensors[name].clone().fill_(float("nan"))
        save_file(tensors, str(folder / "model.safetensors"))

    edits: dict[str, Callable[[Path], None]] = {
        "NaN weights": nan_weight,
        "word_dim 2,000,000": edit_config(lambda c: c["model"].update(word_dim=2_000_000)),
        "a size the weights do not have": edit_config(
            lambda c: c["model"].update(decoder_hidden=c["model"]["decoder_hidden"] + 1)),
        "an unknown setting": edit_config(lambda c: c["model"].update(colour=3)),
        "config.json of 100,000 [": lambda f: (f / "config.json").write_text(DEEP_BRACKETS),
        "a 5,000-digit size": lambda f: (f / "config.json").write_text(
            '{"kind": "seq2seq", "model": {"word_dim": ' + LONG_NUMBER + "}}"),
        "truncated weights": lambda f: (f / "model.safetensors").write_bytes(
            (f / "model.safetensors").read_bytes()[:100]),
        "vocab.json of the wrong shape": lambda f: (f / "vocab.json").write_text('{"words": 5}'),
    }
    folders = {}
    for what, edit in edits.items():
        folder = directory / what.replace(" ", "_").replace(",", "")
        shutil.copytree(good, folder, ignore=shutil.ignore_patterns("baseline"))
        edit(folder)
        folders[what] = folder
    return folders

