"""The typed interfaces that scripts/setup.sh generates with rosidl (drone_ltl_interfaces) work
between real processes over DDS: a message with nested and array fields arrives intact, and the
FlyInstruction action gives feedback, a result, and honours a cancel; the typed messages carry
every key of the JSON they mirror."""
from __future__ import annotations

import math
import textwrap

from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from drone_bridge.interfaces import MISSION_STATUS_KEYS
from drone_ltl_interfaces.action import FlyInstruction
from drone_ltl_interfaces.msg import LtlCandidate, LtlResult, MissionStatus, PlanResult
from ltl_planner_node.interfaces import RESULT_KEYS, SEMANTICS
from ros_graph import python_script, spin_until

KEEP_BOTH = QoSProfile(depth=2, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE)

PUBLISHER = textwrap.dedent("""
    import math, rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from drone_ltl_interfaces.msg import LtlCandidate, LtlResult
    rclpy.init()
    node = rclpy.create_node("typed_publisher")
    keep_both = QoSProfile(depth=2, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                           reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(LtlResult, "/typed/ltl_result", keep_both)
    pub.publish(LtlResult(id="t-1", instruction="Fly to the Ateneum, never over Porthania",
                          postfix="at_ateneum F at_porthania ! G &", score=-0.25,
                          nbest=[LtlCandidate(postfix="at_ateneum F", score=-1.5)],
                          landmarks=["Ateneum", "Porthania"], readback="eventually Ateneum"))
    pub.publish(LtlResult(id="t-2", instruction="to the moon", score=math.nan,
                          error="no known landmark in the instruction"))
    rclpy.spin(node)
""")

ACTION_SERVER = textwrap.dedent("""
    import time, rclpy
    from rclpy.action import ActionServer, CancelResponse
    from rclpy.executors import MultiThreadedExecutor
    from drone_ltl_interfaces.action import FlyInstruction
    from drone_ltl_interfaces.msg import MissionStatus
    rclpy.init()
    node = rclpy.create_node("typed_action_server")

    def fly(handle):
        mission = MissionStatus(id=handle.request.text, state=MissionStatus.STATE_FLYING,
                                total=4, waypoints=2)
        for item in range(1, 4):
            if handle.is_cancel_requested:
                handle.canceled()
                return FlyInstruction.Result(error="aborted")
            mission.items_reached.append(item)
            handle.publish_feedback(FlyInstruction.Feedback(stage="flying", mission=mission))
            time.sleep(0.3 if handle.request.text == "short" else 2.0)
        mission.state, mission.done = MissionStatus.STATE_DONE, True
        handle.succeed()
        return FlyInstruction.Result(mission=mission)

    ActionServer(node, FlyInstruction, "/fly_instruction", fly,
                 cancel_callback=lambda handle: CancelResponse.ACCEPT)
    rclpy.spin(node, MultiThreadedExecutor())
""")


def test_a_typed_message_crosses_processes_intact(spawn, ros_node) -> None:
    received: list[LtlResult] = []
    ros_node.create_subscription(LtlResult, "/typed/ltl_result", received.append, KEEP_BOTH)
    spawn(*python_script(PUBLISHER), name="typed-publisher")
    spin_until(ros_node, lambda: len(received) == 2, 60, "two typed /typed/ltl_result")
    parse, error = received
    assert (parse.id, parse.postfix, parse.score) == ("t-1", "at_ateneum F at_porthania ! G &",
                                                     -0.25)
    assert list(parse.landmarks) == ["Ateneum", "Porthania"] and parse.error == ""
    assert parse.nbest == [LtlCandidate(postfix="at_ateneum F", score=-1.5)]
    assert error.id == "t-2" and error.error and math.isnan(error.score)  # NaN: no score
    assert error.postfix == "" and list(error.nbest) == []


def test_fly_instruction_action_feedback_result_and_cancel(spawn, ros_node) -> None:
    client = ActionClient(ros_node, FlyInstruction, "/fly_instruction")
    spawn(*python_script(ACTION_SERVER), name="typed-action-server")
    spin_until(ros_node, lambda: client.server_is_ready(), 60, "the FlyInstruction server")

    feedback: list[FlyInstruction.Feedback] = []
    sent = client.send_goal_async(FlyInstruction.Goal(text="short"),
                                  feedback_callback=lambda f: feedback.append(f.feedback))
    spin_until(ros_node, sent.done, 30, "the goal to be accepted")
    result = sent.result().get_result_async()
    spin_until(ros_node, result.done, 30, "the action's result")
    mission = result.result().result.mission
    assert mission.state == MissionStatus.STATE_DONE and mission.done
    assert list(mission.items_reached) == [1, 2, 3] and mission.id == "short"
    assert [list(f.mission.items_reached) for f in feedback][-1] == [1, 2, 3]

    sent = client.send_goal_async(FlyInstruction.Goal(text="long"))
    spin_until(ros_node, sent.done, 30, "the second goal to be accepted")
    canceled = sent.result().cancel_goal_async()
    spin_until(ros_node, canceled.done, 30, "the cancel to be answered")
    assert len(canceled.result().goals_canceling) == 1
    result = sent.result().get_result_async()
    spin_until(ros_node, result.done, 30, "the canceled goal's result")
    assert result.result().result.error == "aborted"


def test_typed_messages_carry_every_key_of_their_json() -> None:
    """PlanResult mirrors /plan/result and MissionStatus /mission/status, lassos and laps
    included (a typed subscriber sees everything a JSON one does)."""
    assert set(RESULT_KEYS) <= set(PlanResult.get_fields_and_field_types())
    assert set(MISSION_STATUS_KEYS) <= set(MissionStatus.get_fields_and_field_types())
    assert (PlanResult.SEMANTICS_FINITE, PlanResult.SEMANTICS_INFINITE) == SEMANTICS
    patrol = PlanResult(semantics=PlanResult.SEMANTICS_INFINITE, cells=[3, 5], cycle=[5, 8, 9],
                        cycle_landmarks=["Ateneum"], cycle_cost=412.5, optimal=True)
    assert list(patrol.cycle) == [5, 8, 9] and patrol.cycle_cost == 412.5
    looping = MissionStatus(state=MissionStatus.STATE_FLYING, lap=2,
                            laps=MissionStatus.LAPS_FOREVER)
    assert (looping.lap, looping.laps) == (2, -1)
