"""Zero-shot flight on a map no model was trained for: bringup.py --env prc serves the general
parser, which grounds the PRC campus's landmarks by name, and a route with an avoid clause is
flown; --confirm flies only on yes."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Iterator

import pytest

import bringup
from ltl_parser_node.annotate import spoken_names
from ltl_planner_node.planner import PlanningError, plan
from osm_map_server.environment import Environment
from ros_graph import ROOT, Process, shared_data
from test_bringup import READY, SPEEDUP, current_cell, instruct, mission_end, parse_result, \
    wait_output


def said(env: Environment, name: str) -> str:
    """A landmark as a person says it: "The Commons" for "The Commons - TCB"."""
    return spoken_names(env.landmark(name).name, ())[0]


@pytest.fixture(scope="module")
def prc() -> Environment:
    shared_data("osm-xml/prc.osm")
    return bringup.load_environment_cached("prc")


@pytest.fixture(scope="module")
def prc_graph(tmp_path_factory, prc) -> Iterator[tuple[Process, bringup.Supervisor, Path]]:
    assert not (ROOT / "models" / "prc").exists(), "prc must have no model of its own here"
    run_dir = tmp_path_factory.mktemp("prc")
    proc = Process([sys.executable, str(ROOT / "bringup.py"), "--env", "prc", "--run-dir",
                    str(run_dir), "--speedup", str(SPEEDUP), "--timeout", "120"],
                   run_dir / "bringup.out")
    sup = bringup.Supervisor(None)
    try:
        wait_output(sup, proc, READY, 150)
        yield proc, sup, run_dir
    finally:
        sup.close()
        proc.stop(timeout=30)


def route_with_avoidance(env: Environment, start: int) -> tuple[str, str, str]:
    """First, then and a landmark on the direct route between them that can be avoided."""
    for first in env.landmarks:
        for then in env.landmarks:
            if len({start, first.cell, then.cell}) < 3:
                continue
            direct = plan(env.graph, f"{first.proposition} {then.proposition} F & F", start)
            for crossed in direct.landmarks[1:-1]:
                avoid = env.landmark(crossed)
                if avoid.cell in (start, first.cell, then.cell):
                    continue
                try:
                    plan(env.graph, f"{first.proposition} {then.proposition} F & F "
                                    f"{avoid.proposition} ! G &", start)
                except PlanningError:
                    continue
                return first.name, then.name, avoid.name
    pytest.fail("no route on the PRC map crosses an avoidable landmark")


def test_zero_shot_route_with_an_avoid_clause_is_flown(prc_graph, prc) -> None:
    _, sup, _ = prc_graph
    first, then, avoid = route_with_avoidance(prc, current_cell(sup, prc))
    sup.track.clear()
    text = f"Go to {said(prc, first)}, then {said(prc, then)}, never over {said(prc, avoid)}"
    instruction_id = instruct(sup, text)
    parsed = parse_result(sup, instruction_id)
    assert parsed["error"] is None, parsed
    assert set(parsed["landmarks"]) == {first, then, avoid}, parsed
    mission = mission_end(sup, instruction_id)
    assert mission["state"] == "done", mission
    flown = [prc.cell_at(lat, lon) for lat, lon in sup.track]
    assert prc.landmark(avoid).cell not in flown, f"flew over {avoid}"
    # The order from the vehicle's own item reports: the sampled track can miss a brief
    # excursion into a small cell at simulator speed-up.
    reached = mission["landmarks_reached"]
    assert avoid not in reached and reached[-1] == then, reached
    assert first in reached[:-1], reached


def test_confirm_flies_only_on_yes(prc_graph, prc, tmp_path) -> None:
    _, sup, _ = prc_graph
    goal = next(lm for lm in prc.landmarks if lm.cell != current_cell(sup, prc))
    text = f"fly to {said(prc, goal.name)}"

    def send(answer: str) -> Process:
        proc = Process([sys.executable, str(ROOT / "bringup.py"), "--send", text, "--confirm",
                        "--timeout", "120"], tmp_path / f"send-{answer}.out", stdin=answer)
        proc.popen.wait(timeout=180)
        return proc

    declined = send("n\n")
    assert declined.popen.returncode == 0, declined.output()
    assert "fly this? [y/N]" in declined.output() and "not flown" in declined.output()
    assert "read back" in declined.output()
    flown = send("y\n")
    assert flown.popen.returncode == 0, flown.output()
    assert "landmarks reached: " in flown.output() and goal.name in flown.output()
