"""Bad maps are refused before anything is allocated, with one clear MapError each (real files):
non-finite or out-of-range coordinates, numbers beyond a float, areas and cell counts past the
caps, a landmark list whose "env" is itself, deep JSON. bringup.py says so in one line and starts
nothing; and a valid unregistered .osm is flown with --center/--radius."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from std_msgs.msg import String

import bringup
from fuzz_inputs import KILLERS, bad_landmark_lists
from osm_map_server.environment import MAX_CELLS, MapError, load_environment
from osm_map_server.interfaces import environment_from_json, environment_to_json
from ros_graph import ROOT, shared_data
from test_bringup import start_bringup, wait_output

REASONS = {  # what each bad file's error must say
    "nan latitude": "NaN is not a JSON value", "10**400": "a number of 401 digits",
    "1e400": "out of range",
    "latitude 95": "not a latitude", "longitude 500": "not a latitude",
    "latitude 1e300": "not a latitude", "opposite sides of the world": "a map spans at most",
    "100,000 [": "nested too deeply", "a boolean latitude": "needs 'name'",
    "not UTF-8": "not UTF-8", 'an "env" naming its own file': "leads back to",
    "across the date line": "a map spans at most", "a name of no letters": "no letters",
}


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    return bad_landmark_lists(tmp_path_factory.mktemp("bad-maps"))


@pytest.mark.parametrize("what", sorted(REASONS))
def test_each_bad_landmark_list_is_one_clear_map_error(bad_files, what) -> None:
    with pytest.raises(MapError, match=REASONS[what]) as caught:
        load_environment(str(bad_files[what]))
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("spec, overrides, reason", [
    ("helsinki", {"cell_size": 1.0}, f"at most {MAX_CELLS:,}"),
    ("helsinki", {"radius": 20_000.0, "cell_size": 10.0}, "cells; at most"),
    ("helsinki", {"center": (float("nan"), 24.9)}, "not a latitude"),
    ("helsinki", {"center": (60.0, 500.0)}, "not a latitude"),
    ("helsinki", {"radius": float("inf")}, "radius must be between"),
    ("helsinki", {"n_seeds": True}, "n_seeds must be an integer"),
])
def test_parameters_past_the_caps_are_refused_before_building(spec, overrides, reason) -> None:
    with pytest.raises(MapError, match=reason):
        load_environment(spec, **overrides)


def test_a_landmark_list_may_name_another_environment_but_not_loop(tmp_path) -> None:
    first, second = tmp_path / "first.json", tmp_path / "second.json"
    places = [{"id": 0, "name": "Ateneum", "lat": 60.1703, "lon": 24.9442}]
    first.write_text(json.dumps({"env": str(second), "landmarks": places}))
    second.write_text(json.dumps({"env": str(first), "landmarks": places}))
    with pytest.raises(MapError, match="leads back to"):
        load_environment(str(first))


@pytest.mark.parametrize("name", sorted(KILLERS))
def test_a_bad_map_graph_message_is_a_map_error(name) -> None:
    with pytest.raises(MapError):
        environment_from_json(KILLERS[name])


def test_a_map_graph_with_impossible_values_is_a_map_error() -> None:
    good = json.loads(environment_to_json(load_environment("helsinki")))
    for broken in ({**good, "origin": {"lat": 95.0, "lon": 24.9}},
                   {**good, "edges": [[0, 1, -5.0]]},
                   {**good, "cells": [0] * (MAX_CELLS + 1)}):  # refused before reading one
        with pytest.raises(MapError):
            environment_from_json(json.dumps(broken))


@pytest.mark.parametrize("args, reason", [
    (["--env", "latitude 1e300"], "not a latitude"),
    (["--env", 'an "env" naming its own file'], "leads back to"),
    (["--env", "100,000 ["], "nested too deeply"),
    (["--env", "/nonexistent/area.osm"], "does not exist"),
    (["--env", "helsinki", "--center", "95,500"], "not a latitude"),
    (["--env", "helsinki", "--radius", "1e9"], "radius must be between"),
])
def test_bringup_reports_a_bad_map_in_one_line_and_starts_nothing(bad_files, tmp_path, args,
                                                                   reason) -> None:
    argv = [bad_files.get(a, a) for a in args]
    done = subprocess.run([sys.executable, str(ROOT / "bringup.py"), "--run-dir",
                           str(tmp_path), *map(str, argv)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    assert reason in done.stderr and "Traceback" not in done.stderr + done.stdout
    assert done.stderr.startswith("error: ") and "started" not in done.stdout


def test_bringup_needs_a_centre_for_an_unregistered_osm_file(tmp_path) -> None:
    osm = shared_data("osm-xml", "prc.osm")
    done = subprocess.run([sys.executable, str(ROOT / "bringup.py"), "--run-dir",
                           str(tmp_path), "--env", str(osm)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2 and "--center LAT,LON --radius METRES" in done.stderr


def test_an_unregistered_osm_file_is_flown_with_center_and_radius(tmp_path) -> None:
    """The map server, the SITL's home and the planner all use the file's region; a task for
    one of its landmarks is planned and flown to the end."""
    osm = shared_data("osm-xml", "prc.osm")
    proc = start_bringup(tmp_path / "prc", "--env", str(osm), "--center", "30.3868,-97.7288",
                         "--radius", "450")
    sup = bringup.Supervisor(None)
    try:
        wait_output(sup, proc, "graph ready", 150)
        sup.spin_until(lambda: sup.map_json is not None, 30, "the latched map")
        env = environment_from_json(sup.map_json)
        assert env.name == "prc" and env.source == str(osm.resolve())
        assert len(env.landmarks) >= 2
        goal = next(lm for lm in env.landmarks if lm.cell != env.home_cell)
        task = f"{goal.proposition} F"
        parse_pub = sup.node.create_publisher(String, "/ltl/result", 10)
        task_pub = sup.node.create_publisher(String, "/ltl/task", 10)
        sup.spin_until(lambda: task_pub.get_subscription_count() > 0
                       and parse_pub.get_subscription_count() > 0, 30, "the planner")
        parse_pub.publish(String(data=json.dumps({  # what the parser would say first
            "id": "prc-1", "instruction": f"Go to {goal.name}", "postfix": task, "infix": None,
            "score": 0.0, "nbest": [], "landmarks": [], "readback": None, "error": None})))
        task_pub.publish(String(data=task))
        planned = sup.await_result("/plan/result", "prc-1", 60, "the plan", bringup.is_plan)
        assert planned["error"] is None and planned["landmarks"][-1] == goal.name
        mission = sup.await_result("/mission/status", "prc-1", 120, "the flight",
                                   bringup.mission_ended)
        assert mission["state"] == "done", mission
        assert mission["landmarks_reached"][-1] == goal.name
    finally:
        sup.close()
        proc.stop(timeout=30)
