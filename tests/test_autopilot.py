"""Autopilot profiles: ArduPilot and PX4 mode names from HEARTBEAT custom_mode, the
MAV_CMD_DO_SET_MODE parameters for a name, and missions numbered with or without home."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drone_bridge.autopilot import ARDUPILOT, PX4, autopilot_of
from drone_bridge.mission import MAV_CMD_DO_JUMP, MissionItem, build_mission


class Heartbeat:
    def __init__(self, autopilot: int):
        self.autopilot = autopilot


def test_the_heartbeat_says_which_autopilot() -> None:
    assert autopilot_of(Heartbeat(mavlink.MAV_AUTOPILOT_PX4)) is PX4
    assert autopilot_of(Heartbeat(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)) is ARDUPILOT
    assert autopilot_of(Heartbeat(mavlink.MAV_AUTOPILOT_GENERIC)) is ARDUPILOT


def test_px4_modes_pack_main_and_sub_mode_as_qgroundcontrol_names_them() -> None:
    # custom_mode = main << 16 | sub << 24 (px4_custom_mode.h): AUTO is main mode 4
    assert PX4.mode_name((4 << 16) | (4 << 24)) == "AUTO.MISSION"
    assert PX4.mode_name((4 << 16) | (3 << 24)) == "AUTO.LOITER"
    assert PX4.mode_name((4 << 16) | (5 << 24)) == "AUTO.RTL"
    assert PX4.mode_name((4 << 16) | (6 << 24)) == "AUTO.LAND"
    assert PX4.mode_name(3 << 16) == "POSCTL"
    assert PX4.mode_params("AUTO.MISSION") == (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)
    assert (PX4.hold, PX4.mission, PX4.rtl, PX4.land) == ("AUTO.LOITER", "AUTO.MISSION",
                                                          "AUTO.RTL", "AUTO.LAND")
    assert not PX4.home_is_item_0 and not PX4.takeoff_in_hold


def test_ardupilot_copter_modes_are_the_custom_mode_numbers() -> None:
    assert [ARDUPILOT.mode_name(n) for n in (0, 3, 4, 6, 9, 17)] == \
        ["STABILIZE", "AUTO", "GUIDED", "RTL", "LAND", "BRAKE"]
    assert ARDUPILOT.mode_params("GUIDED") == (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 0)
    assert ARDUPILOT.mode_name(99) == "Mode(99)"
    with pytest.raises(KeyError, match="mode AUTO.MISSION is not known for ArduPilot"):
        ARDUPILOT.mode_params("AUTO.MISSION")


def test_a_mission_for_px4_has_no_home_item_and_its_numbers_move_with_it() -> None:
    mission = build_mission([(47.0, 8.0), (47.001, 8.0)], 20.0, landmarks={1: "Tower"})
    jump = MissionItem(len(mission.items), MAV_CMD_DO_JUMP, param1=2.0, param2=3.0)
    mission.items.append(jump)
    px4 = mission.for_autopilot(home_is_item_0=False)
    assert [i.seq for i in px4.items] == list(range(len(mission.items) - 1))
    assert px4.items[0].command == mission.items[1].command  # NAV_TAKEOFF comes first
    assert px4.landmarks == {2: "Tower"} and mission.landmarks == {3: "Tower"}
    assert px4.items[-1].param1 == 1.0  # DO_JUMP's target seq moved by one too
    assert px4.first_flown_seq == 0 and px4.first_seq_after_takeoff == 1
    back = px4.for_autopilot(home_is_item_0=True)
    assert [(i.seq, i.command, i.x, i.y) for i in back.items[1:]] == \
        [(i.seq, i.command, i.x, i.y) for i in mission.items[1:]]
    assert math.isnan(mission.items[2].param4)  # yaw unchanged, not "face north"
