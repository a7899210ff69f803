"""The one reader (and writer) of the JSON that travels on the graph's topics and sits in its
files: every message or file is read with limits, so that no input can exhaust the stack, the
memory or Python's integer conversion, and every string read back can be published again.

    payload = read_json(msg.data, "/ltl/result")      # PayloadError (a ValueError) if bad
    text = write_json(result)                          # always encodable as UTF-8

Limits, each a clear PayloadError naming the topic or file:
- size: at most `max_chars` characters (MAX_MESSAGE_CHARS unless the caller allows more);
- depth: at most `max_depth` nested arrays/objects, checked on the text before decoding (the
  C decoder would otherwise recurse until RecursionError);
- numbers: at most MAX_NUMBER_CHARS characters per literal (a 5,000-digit integer would hit
  Python's int digit limit, `sys.set_int_max_str_digits`), finite floats only; NaN and
  Infinity, which JSON does not have, are refused;
- encoding: bytes must be UTF-8; a lone surrogate escape (`"\\ud800"`, which no UTF-8 text can
  carry) becomes U+FFFD, as decoders do with malformed input, so echoing it cannot fail.
"""
from __future__ import annotations

import json
import math
import re
from typing import Any

MAX_MESSAGE_CHARS = 1_000_000
"""Default size limit: far above any result or status the graph sends (the map has its own)."""
MAX_DEPTH = 32
"""Default nesting limit: the graph's deepest payload (the map graph's polygons) has 5 levels."""
MAX_NUMBER_CHARS = 64
"""Longest number literal: a float's 17 significant digits with sign and exponent fit easily."""

# A whole string literal (possessive, so a failed match never rescans), or one bracket, or a
# quote that opens no complete string.
_TOKEN = re.compile(r'"[^"\\]*+(?:\\.[^"\\]*+)*+"|[\[\]{}"]')
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F]")
_SURROGATE = re.compile("[\ud800-\udfff]")


class PayloadError(ValueError):
    """A JSON payload is unreadable (too big, too deep, bad number or encoding), lacks a key,
    or has a value of the wrong type."""


def read_json(text: str | bytes, what: str, *, max_chars: int = MAX_MESSAGE_CHARS,
              max_depth: int = MAX_DEPTH) -> Any:
    """Decode one JSON document within the limits above; `what` (a topic or a file) starts
    every error message."""
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as err:
            raise PayloadError(f"{what} is not UTF-8: {err}") from None
    if not isinstance(text, str):
        raise PayloadError(f"{what}: expected JSON text, got {type(text).__name__}")
    if len(text) > max_chars:
        raise PayloadError(f"{what} is too large: {len(text):,} characters "
                           f"(at most {max_chars:,})")
    if _too_deep(text, max_depth):
        raise PayloadError(f"{what} is nested too deeply (more than {max_depth} levels of "
                           "arrays and objects)")
    try:
        payload = json.loads(text, parse_int=_integer, parse_float=_float,
                             parse_constant=_constant)
    except json.JSONDecodeError as err:
        raise PayloadError(f"{what} is not JSON: {err}") from None
    except _NumberError as err:
        raise PayloadError(f"{what}: {err}") from None
    except (RecursionError, MemoryError) as err:  # beyond the checks above; never fatal
        raise PayloadError(f"{what} cannot be decoded: {type(err).__name__}") from None
    return _without_surrogates(payload) if _SURROGATE_ESCAPE.search(text) else payload


def write_json(payload: Any) -> str:
    """Compact JSON that any reader takes: no NaN or Infinity (ValueError), non-ASCII text
    kept as it is, and any lone surrogate replaced so that the text encodes as UTF-8."""
    return publishable(json.dumps(payload, ensure_ascii=False, allow_nan=False,
                                  separators=(",", ":")))


def publishable(text: str) -> str:
    """The text with every lone surrogate (which UTF-8 cannot encode, so a publish would
    fail) replaced by U+FFFD."""
    return _SURROGATE.sub("\ufffd", text)


class _NumberError(ValueError):
    pass


def _too_deep(text: str, max_depth: int) -> bool:
    """Whether the brackets outside strings nest deeper than max_depth, in one linear pass
    without recursion. A text that is malformed (an unterminated string, unbalanced brackets)
    is left to the decoder to report."""
    depth = 0
    for token in _TOKEN.finditer(text):
        start, end = token.span()
        char = text[start]
        if char == '"':
            if end - start == 1:
                return False  # a quote no string closes: malformed
        elif char in "[{":
            depth += 1
            if depth > max_depth:
                return True
        else:
            depth -= 1
    return False


def _integer(literal: str) -> int:
    if len(literal) > MAX_NUMBER_CHARS:
        raise _NumberError(f"a number of {len(literal):,} digits (at most "
                           f"{MAX_NUMBER_CHARS})")
    return int(literal)


def _float(literal: str) -> float:
    if len(literal) > MAX_NUMBER_CHARS:
        raise _NumberError(f"a number of {len(literal):,} characters (at most "
                           f"{MAX_NUMBER_CHARS})")
    value = float(literal)
    if not math.isfinite(value):
        raise _NumberError(f"the number {literal} is out of range")
    return value


def _constant(name: str) -> Any:
    raise _NumberError(f"{name} is not a JSON value")


def _without_surrogates(value: Any) -> Any:
    """Replace lone surrogates in every string and key (the depth is already bounded)."""
    if isinstance(value, str):
        return publishable(value)
    if isinstance(value, list):
        return [_without_surrogates(v) for v in value]
    if isinstance(value, dict):
        return {publishable(k): _without_surrogates(v) for k, v in value.items()}
    return value
