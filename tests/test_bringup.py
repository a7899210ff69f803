"""The product as a user meets it: bringup.py starts the whole graph (real processes, real DDS,
real UDP MAVLink to the SITL), and instructions published on /instruction get flown."""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Iterator

import pytest

import bringup
from ltl_planner_node.planner import PlanningError, plan
from osm_map_server.environment import Environment
from ros_graph import ROOT, Process

SPEEDUP = 25.0
READY = "graph ready"


def start_bringup(run_dir: Path, *args: str) -> Process:
    run_dir.mkdir(parents=True, exist_ok=True)
    return Process([sys.executable, str(ROOT / "bringup.py"), "--run-dir", str(run_dir),
                    "--speedup", str(SPEEDUP), "--timeout", "120", *args],
                   run_dir / "bringup.out")


def wait_output(sup: bringup.Supervisor, proc: Process, text: str, timeout: float) -> None:
    def seen() -> bool:
        if proc.popen.poll() is not None and text not in proc.output():
            pytest.fail(f"bringup exited ({proc.popen.returncode}) before '{text}':\n"
                        f"{proc.output()}")
        return text in proc.output()
    sup.spin_until(seen, timeout, f"bringup to print '{text}'")


@pytest.fixture(scope="module")
def helsinki() -> Environment:
    return bringup.load_environment_cached("helsinki")


@pytest.fixture(scope="module")
def graph(tmp_path_factory) -> Iterator[tuple[Process, bringup.Supervisor]]:
    """One running graph on the Helsinki default, shared by the flights of this module."""
    if not (ROOT / "models" / "helsinki" / "config.json").exists():
        pytest.fail("models/helsinki is missing: the parser has no model to serve")
    proc = start_bringup(tmp_path_factory.mktemp("graph"))
    sup = bringup.Supervisor(None)
    try:
        wait_output(sup, proc, READY, 150)
        yield proc, sup
    finally:
        sup.close()
        proc.stop(timeout=30)
    assert "every node stopped" in proc.output()


def instruct(sup: bringup.Supervisor, text: str) -> str:
    instruction_id = f"test-{time.monotonic_ns()}"
    sup.send(text, instruction_id, 30)
    return instruction_id


def mission_end(sup: bringup.Supervisor, instruction_id: str, timeout: float = 120) -> dict:
    return sup.await_result("/mission/status", instruction_id, timeout,
                            f"the mission of {instruction_id} to end", bringup.mission_ended)


def parse_result(sup: bringup.Supervisor, instruction_id: str) -> dict:
    return sup.await_result("/ltl/result", instruction_id, 30, "the parser's answer")


def current_cell(sup: bringup.Supervisor, env: Environment) -> int:
    sup.spin_until(lambda: bool(sup.track), 20, "a fix from the drone")
    return env.cell_at(*sup.track[-1])


def test_every_node_runs_under_its_own_name_and_the_supervisor_under_a_fixed_one(graph) -> None:
    _, sup = graph
    wanted = {*bringup.ROS_NODES, bringup.SUPERVISOR_NAME}
    sup.spin_until(lambda: wanted <= set(sup.node.get_node_names()), 30, f"nodes {wanted}")


def test_bad_instructions_get_errors_and_the_graph_keeps_serving(graph) -> None:
    _, sup = graph
    for text in ["", "   ", "x" * 1001, "Fly to the moon base and back\x07",
                 "Fly to the moon base and back"]:
        result = parse_result(sup, instruct(sup, text))
        assert result["error"], f"no error for {text[:40]!r}: {result}"
        assert result["postfix"] is None
    result = parse_result(sup, instruct(sup, "Fly to the Ateneum"))
    assert result["error"] is None and "at_ateneum" in result["postfix"]


def test_instruction_flies_named_landmarks_in_order_and_lands(graph, helsinki) -> None:
    _, sup = graph
    instruction_id = instruct(sup, "Fly to Kinopalatsi, then go to the Finnish National Theatre")
    mission = mission_end(sup, instruction_id)
    assert mission["state"] == "done", mission
    reached = mission["landmarks_reached"]
    assert "Kinopalatsi" in reached and reached[-1] == "Finnish National Theatre", reached
    assert reached.index("Kinopalatsi") < len(reached) - 1
    sup.spin_until(sup.landed, 60, "landing and disarming")
    landed_cell = current_cell(sup, helsinki)
    assert helsinki.graph.nodes[landed_cell]["landmark"] == "Finnish National Theatre"


def avoidable_task(env: Environment, start: int) -> tuple[str, str]:
    """A goal whose shortest route crosses another landmark, which can still be avoided."""
    for goal in env.landmarks:
        if goal.cell == start:
            continue
        direct = plan(env.graph, f"{goal.proposition} F", start)
        for crossed in direct.landmarks[1:-1]:
            avoid = env.landmark(crossed)
            if avoid.cell in (start, goal.cell):
                continue
            try:
                plan(env.graph, f"{goal.proposition} F {avoid.proposition} ! G &", start)
            except PlanningError:
                continue
            return goal.name, avoid.name
    pytest.fail("no goal in Helsinki has an avoidable landmark on its direct route")


def test_avoid_instruction_keeps_the_track_out_of_the_avoided_cell(graph, helsinki) -> None:
    _, sup = graph
    goal, avoid = avoidable_task(helsinki, current_cell(sup, helsinki))
    sup.track.clear()
    instruction_id = instruct(sup, f"Go to {goal} but never fly over {avoid}")
    parsed = parse_result(sup, instruction_id)
    assert parsed["error"] is None, parsed
    mission = mission_end(sup, instruction_id)
    assert mission["state"] == "done", mission
    avoided_cell = helsinki.landmark(avoid).cell
    flown_cells = {helsinki.cell_at(lat, lon) for lat, lon in sup.track}
    assert avoided_cell not in flown_cells, f"flew over {avoid}"
    assert helsinki.landmark(goal).cell in flown_cells


def test_second_instruction_mid_flight_replaces_the_first(graph, helsinki) -> None:
    _, sup = graph
    start = current_cell(sup, helsinki)
    far = max(helsinki.landmarks, key=lambda lm: plan(helsinki.graph, f"{lm.proposition} F",
                                                     start).cost)
    first = instruct(sup, f"Fly to {far.name}")
    sup.await_result("/mission/status", first, 60, "the first mission to fly",
                     lambda status: status["state"] == "flying")
    near = next(lm for lm in helsinki.landmarks if lm.cell not in (start, far.cell))
    second = instruct(sup, f"Go to {near.name}")
    assert mission_end(sup, first)["state"] == "replaced"
    mission = mission_end(sup, second)
    assert mission["state"] == "done" and mission["landmarks_reached"][-1] == near.name
