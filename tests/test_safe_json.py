"""The one JSON reader of the graph's topics and files: every limit is a clear PayloadError (never
RecursionError, ValueError from the int digit limit, MemoryError or a hang), and whatever it
reads can be written and published again."""
from __future__ import annotations

import json

import pytest

from fuzz_inputs import DEEP_BRACKETS, KILLERS, LONG_NUMBER, LONE_SURROGATE
from osm_map_server.safe_json import (MAX_DEPTH, PayloadError, publishable, read_json,
                                      write_json)


@pytest.mark.parametrize("text, reason", [
    (DEEP_BRACKETS, "nested too deeply"),
    ('{"a":' * 100_000, "nested too deeply"),
    ("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), "nested too deeply"),
    (LONG_NUMBER, "5,000 digits"),
    ('{"id": ' + LONG_NUMBER + "}", "5,000 digits"),
    ("0." + "1" * 5000, "5,002 characters"),
    ("1e400", "out of range"), ("-1e400", "out of range"),
    ("NaN", "NaN is not a JSON value"), ("[Infinity]", "Infinity is not a JSON value"),
    ("hello", "not JSON"), ("", "not JSON"), ('{"a": 1', "not JSON"),
    ('"' + '\\"' * 200_000, "not JSON"),  # an unterminated string: linear, no rescans
    (b'{"a": "\xff"}', "not UTF-8"),
])
def test_each_limit_is_a_clear_error(text, reason) -> None:
    with pytest.raises(PayloadError, match=reason) as caught:
        read_json(text, "/some/topic")
    assert str(caught.value).startswith("/some/topic")


def test_size_limit_is_checked_first_and_can_be_raised() -> None:
    text = json.dumps(["x" * 100])
    with pytest.raises(PayloadError, match="too large: 104 characters"):
        read_json(text, "/t", max_chars=100)
    assert read_json(text, "/t", max_chars=200) == ["x" * 100]


def test_depth_at_the_limit_and_brackets_inside_strings_are_fine() -> None:
    at_limit = "[" * MAX_DEPTH + "]" * MAX_DEPTH
    assert read_json(at_limit, "/t") is not None
    assert read_json(json.dumps({"text": "[" * 10_000}), "/t") == {"text": "[" * 10_000}
    assert read_json('["a\\"[[[[", {"b": "\\\\"}]', "/t") == ['a"[[[[', {"b": "\\"}]


def test_lone_surrogates_become_replacement_characters_pairs_stay() -> None:
    payload = read_json(f'{{"id": "{LONE_SURROGATE}", "{LONE_SURROGATE}k": ['
                        f'"a{LONE_SURROGATE}b", "\\ud83d\\ude81"]}}', "/t")
    assert payload == {"id": "\ufffd", "\ufffdk": ["a\ufffdb", "\U0001f681"]}
    write_json(payload).encode("utf-8")  # publishable


def test_writer_output_always_encodes_and_refuses_nan() -> None:
    text = write_json({"echo": "bad \ud800 text", "ok": "Töölö \U0001f681"})
    assert text.encode("utf-8") and read_json(text, "/t")["ok"] == "Töölö \U0001f681"
    assert publishable("a\udfffb") == "a\ufffdb"
    with pytest.raises(ValueError):
        write_json({"cost": float("nan")})


@pytest.mark.parametrize("name", sorted(KILLERS))
def test_no_killer_message_escapes_as_anything_but_a_payload_error(name) -> None:
    try:
        payload = read_json(KILLERS[name], "/t")
    except PayloadError:
        return
    write_json(payload).encode("utf-8")  # what reads must be publishable again


@pytest.mark.parametrize("name", ["100,000 [", "5,000-digit number", "NaN", "wrong types"])
def test_a_corrupt_signing_store_is_ignored_not_fatal(tmp_path, name) -> None:
    from drone_bridge.sitl_link import load_signing_state

    store = tmp_path / "signing.json"
    store.write_text(KILLERS[name])
    assert load_signing_state(str(store)) == {}
