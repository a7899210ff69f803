"""Reading a saved parser's files without trusting them: config.json and vocab.json through the
graph's safe JSON reader, and model.safetensors checked against the network it is meant for
before a single tensor is allocated, then checked to hold only finite numbers.

A config.json that asks for word_dim 2,000,000 is refused from the file's header (no 2.6 GB
allocation), and NaN weights are refused at load instead of making every later parse fail.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Mapping, TypeVar

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file
from torch import nn

from osm_map_server.safe_json import PayloadError, read_json

MAX_PARAMETERS = 50_000_000
"""Largest network a parser may have (ours have about 100,000 parameters)."""
MAX_JSON_CHARS = 50_000_000
"""Largest config.json or vocab.json read."""

Module = TypeVar("Module", bound=nn.Module)


class ModelFileError(ValueError):
    """A model file that cannot be used; the message names the file and the problem."""


def read_model_json(path: Path) -> Any:
    """A model folder's JSON file, read with the size, depth and number limits."""
    try:
        return read_json(Path(path).read_bytes(), str(path), max_chars=MAX_JSON_CHARS)
    except OSError as err:
        raise ModelFileError(f"cannot read {path}: {err.strerror or err}") from None
    except PayloadError as err:
        raise ModelFileError(str(err)) from None


def load_network(build: Callable[[], Module], path: Path,
                 missing: Mapping[str, torch.Tensor] | None = None) -> Module:
    """The network `build()` makes, with its weights from the safetensors file at `path`.

    `build` runs on the meta device first (no memory), so that a configuration too large, or
    not matching the file's tensors name for name and shape for shape, is refused before
    anything is allocated; `missing` supplies tensors an older file may lack. The file's
    tensors must all be finite."""
    path = Path(path)
    with torch.device("meta"):
        blueprint = build()
    expected = {name: tuple(t.shape) for name, t in blueprint.state_dict().items()}
    size = sum(math.prod(shape) for shape in expected.values())
    if size > MAX_PARAMETERS:
        raise ModelFileError(f"{path.parent / 'config.json'} describes a network of {size:,} "
                             f"parameters; at most {MAX_PARAMETERS:,}")
    try:
        with safe_open(str(path), framework="pt") as file:
            found = {name: tuple(file.get_slice(name).get_shape()) for name in file.keys()}
    except (OSError, SafetensorError) as err:
        raise ModelFileError(f"cannot read {path}: {err}") from None
    found.update({name: tuple(t.shape) for name, t in (missing or {}).items()
                  if name not in found})
    _check_shapes(path, expected, found)
    tensors = load_file(str(path))
    tensors.update({name: t for name, t in (missing or {}).items() if name not in tensors})
    bad = next((name for name, t in tensors.items()
                if t.is_floating_point() and not bool(torch.isfinite(t).all())), None)
    if bad is not None:
        raise ModelFileError(f"{path}: tensor {bad!r} holds NaN or infinite weights")
    blueprint.load_state_dict(tensors, assign=True)
    return blueprint


def _check_shapes(path: Path, expected: dict[str, tuple[int, ...]],
                  found: dict[str, tuple[int, ...]]) -> None:
    absent = sorted(set(expected) - set(found))
    if absent:
        raise ModelFileError(f"{path} lacks tensor(s) {absent[:5]} of the configured network")
    extra = sorted(set(found) - set(expected))
    if extra:
        raise ModelFileError(f"{path} holds tensor(s) {extra[:5]} the configured network has "
                             "not")
    for name, shape in expected.items():
        if found[name] != shape:
            raise ModelFileError(f"{path}: tensor {name!r} is {list(found[name])}, but "
                                 f"config.json and vocab.json make it {list(shape)}")


def checked_sizes(values: Mapping[str, Any], limits: Mapping[str, tuple[type, float, float]],
                  what: str) -> dict[str, Any]:
    """`values` (e.g. config.json's "model"), each a number of its type within its limits
    (low, high inclusive); an unknown key or a bad value is a ModelFileError."""
    unknown = sorted(set(values) - set(limits))
    if unknown:
        raise ModelFileError(f"{what}: unknown setting(s) {unknown[:5]}; known: "
                             f"{sorted(limits)}")
    for key, value in values.items():
        kind, low, high = limits[key]
        ok_type = isinstance(value, (int, float) if kind is float else kind) \
            and not isinstance(value, bool)
        if not (ok_type and low <= value <= high):
            kind_name = "an integer" if kind is int else "a number"
            raise ModelFileError(f"{what}: {key} must be {kind_name} in {low:g}..{high:g}, "
                                 f"got {value!r:.40}")
    return dict(values)
