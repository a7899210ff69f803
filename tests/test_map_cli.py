"""osm-map on the command line: info, render (a real PNG), simulate (JSON lines)."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ros_graph import shared_data

OSM_MAP = [sys.executable, "-m", "osm_map_server.cli"]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*OSM_MAP, *args], capture_output=True, text=True, timeout=300)


def test_info_json_lists_landmarks_counts_bounds_origin() -> None:
    done = run("info", "--env", "helsinki", "--json")
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)
    assert info["origin"] == {"lat": 60.1716, "lon": 24.9443}
    assert info["cells"] > 100 and info["edges"] > info["cells"] and info["connected"]
    assert info["bounds"]["south"] < 60.1716 < info["bounds"]["north"]
    station = next(lm for lm in info["landmarks"] if lm["name"].startswith("Helsinki Central"))
    assert station["proposition"] == "at_helsinki_central_railway_station"
    assert set(station) >= {"name", "proposition", "lat", "lon", "cell"}


def test_info_text_on_an_osm_file() -> None:
    path = shared_data("osm-xml", "prc.osm")
    done = run("info", "--env", str(path), "--center", "30.3868,-97.7288", "--radius", "450")
    assert done.returncode == 0, done.stderr
    assert "landmarks:" in done.stdout and "at_the_commons_tcb" in done.stdout


def test_render_writes_a_png_with_a_path(tmp_path) -> None:
    out = tmp_path / "map.png"
    done = run("render", "--env", "helsinki", "--out", str(out), "--path",
               "Helsinki Central Railway Station,Ateneum,Finnish National Theatre")
    assert done.returncode == 0, done.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 50_000


def test_simulate_writes_json_lines(tmp_path) -> None:
    shared_data("rss2020-osm", "boston", "landmarks.json")
    out = tmp_path / "trajectories.jsonl"
    done = run("simulate", "--env", "boston", "--n", "40", "--seed", "5", "--out", str(out))
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(rows) == 40
    assert set(rows[0]) >= {"cells", "landmarks", "alt_cells", "alt_landmarks", "start", "goal",
                            "k", "length_m"}
    again = tmp_path / "again.jsonl"
    run("simulate", "--env", "boston", "--n", "40", "--seed", "5", "--out", str(again))
    assert again.read_text() == out.read_text()


@pytest.mark.parametrize("args, message", [
    (("info", "--env", "atlantis"), "unknown environment 'atlantis'"),
    (("info", "--env", "helsinki", "--radius", "-4"), "radius must be between"),
    (("render", "--env", "helsinki", "--out", "x.png", "--path", "Ateneum,Big Ben"),
     "no landmark 'Big Ben'"),
])
def test_errors_are_one_line(args, message) -> None:
    done = run(*args)
    assert done.returncode == 1
    assert message in done.stderr and "Traceback" not in done.stderr
