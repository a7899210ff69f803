"""Mission building: path thinning that keeps landmarks, ENU -> lat/lon -> degE7 round trip,
the item layout ArduPilot expects, QGroundControl .plan export/import, bad input."""
from __future__ import annotations

import json
import math

import pytest

from drone_bridge import mission as m
from drone_bridge.fence import Zone
from osm_map_server.geodesy import LocalFrame

FRAME = LocalFrame(42.3601, -71.0942)


def test_thinning_drops_collinear_points_but_keeps_ends_bends_and_landmarks() -> None:
    straight = [(float(x), 0.0) for x in range(0, 101, 10)]  # 11 points on a line
    bend = straight + [(100.0, 10.0), (100.0, 20.0)]
    assert m.thin_collinear(straight) == [0, 10]
    assert m.thin_collinear(bend) == [0, 10, 12]
    assert m.thin_collinear(bend, keep={3, 7}) == [0, 3, 7, 10, 12]
    wobble = [(0.0, 0.0), (10.0, 0.4), (20.0, 0.0)]
    assert m.thin_collinear(wobble, tolerance=0.5) == [0, 2]
    assert m.thin_collinear(wobble, tolerance=0.3) == [0, 1, 2]


def test_mission_from_path_layout_and_landmark_waypoints() -> None:
    points = [(0.0, 0.0), (50.0, 0.0), (100.0, 0.0), (100.0, 80.0)]
    mission = m.mission_from_path(points, FRAME, altitude=25.0, end_action="land",
                                  landmarks={1: "Kresge"}, home=(42.3601, -71.0942, 12.0))
    kinds = [item.command for item in mission.items]
    assert kinds == [m.MAV_CMD_NAV_WAYPOINT, m.MAV_CMD_NAV_TAKEOFF, m.MAV_CMD_NAV_WAYPOINT,
                     m.MAV_CMD_NAV_WAYPOINT, m.MAV_CMD_NAV_WAYPOINT, m.MAV_CMD_NAV_WAYPOINT,
                     m.MAV_CMD_NAV_LAND]
    assert [item.seq for item in mission.items] == list(range(7))
    assert mission.items[0].frame == m.MAV_FRAME_GLOBAL_INT and mission.items[0].z == 12.0
    flown = mission.items[1:]
    assert all(item.frame == m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT for item in flown)
    assert all(item.z == 25.0 for item in flown[:-1]) and flown[-1].z == 0.0
    # the collinear (50, 0) stays because it is a landmark; it is item 3
    assert mission.landmarks == {3: "Kresge"}
    assert mission.takeoff_altitude == 25.0 and mission.first_seq_after_takeoff == 2
    rtl = m.mission_from_path(points, FRAME, 25.0, "rtl")
    assert rtl.items[-1].command == m.MAV_CMD_NAV_RETURN_TO_LAUNCH
    assert len(rtl.items) == 2 + 3 + 1  # (50, 0) thinned away without a landmark


def test_waypoints_round_trip_enu_to_deg_e7_within_a_centimetre() -> None:
    points = [(-812.5, 433.25), (0.0, 0.0), (1234.5, -987.0)]
    mission = m.mission_from_path(points, FRAME, 30.0, thin_tolerance=0.0)
    for item, (east, north) in zip(mission.items[2:5], points):
        assert isinstance(item.x, int) and isinstance(item.y, int)
        e, n, _ = FRAME.to_enu(item.lat, item.lon)
        assert math.hypot(e - east, n - north) < 0.01  # degE7 is ~1 cm


def test_plan_export_import_round_trip(tmp_path) -> None:
    mission = m.build_mission([(42.36, -71.09), (42.361, -71.091)], 40.0, "land",
                              home=(42.3599, -71.0899, 5.0))
    path = tmp_path / "route.plan"
    m.save_plan(mission, path)
    doc = json.loads(path.read_text())
    assert doc["fileType"] == "Plan" and doc["mission"]["version"] == 2
    assert doc["mission"]["plannedHomePosition"] == [42.3599, -71.0899, 5.0]
    first = doc["mission"]["items"][0]
    assert first["type"] == "SimpleItem" and first["command"] == 22 and first["frame"] == 3
    assert len(first["params"]) == 7 and first["params"][6] == 40.0
    back = m.load_waypoint_file(path, altitude=99.0)  # a .plan keeps its own altitudes
    assert back.home == mission.home
    assert [(i.seq, i.command, i.frame, i.x, i.y, i.z) for i in back.items] == \
        [(i.seq, i.command, i.frame, i.x, i.y, i.z) for i in mission.items]


def test_plan_export_writes_what_qgroundcontrol_writes() -> None:
    """RTL in frame 2 with no position or altitude keys, yaw (param4) null, home with its
    altitude, the vehicle's firmwareType, the avoid zones in geoFence, doJumpId from 1."""
    mission = m.build_mission([(42.36, -71.09), (42.361, -71.091)], 40.0, "rtl",
                              home=(42.3599, -71.0899, 12.5))
    zone = Zone([(42.3605, -71.0905), (42.3605, -71.0895), (42.3610, -71.0900)], True, "Garage")
    doc = json.loads(m.plan_to_json(mission, zones=[zone], firmware_type=12))  # 12: PX4
    items = doc["mission"]["items"]
    takeoff, waypoint, rtl = items[0], items[1], items[-1]
    assert [i["doJumpId"] for i in items] == [1, 2, 3, 4]
    assert takeoff["params"][3] is None and waypoint["params"][3] is None
    assert waypoint["AltitudeMode"] == 1 and waypoint["Altitude"] == 40.0
    assert rtl == {"autoContinue": True, "command": 20, "doJumpId": 4, "frame": 2,
                   "params": [0, 0, 0, 0, 0, 0, 0], "type": "SimpleItem"}
    assert doc["mission"]["plannedHomePosition"] == [42.3599, -71.0899, 12.5]
    assert doc["mission"]["firmwareType"] == 12
    assert doc["geoFence"]["polygons"] == [{"inclusion": False, "version": 1, "polygon": [
        [42.3605, -71.0905], [42.3605, -71.0895], [42.3610, -71.0900]]}]
    back = m.plan_from_json(json.dumps(doc))
    assert [(i.command, i.x, i.y) for i in back.items[1:]] == \
        [(i.command, i.x, i.y) for i in mission.items[1:]]


def test_plan_import_reads_a_qgroundcontrol_file_with_nulls() -> None:
    qgc = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
           "mission": {"version": 2, "plannedHomePosition": [47.39, 8.54, 488],
                       "items": [{"type": "SimpleItem", "command": 16, "frame": 3,
                                  "autoContinue": True, "doJumpId": 1,
                                  "params": [0, 0, 0, None, 47.3905, 8.5405, 50]}]}}
    mission = m.plan_from_json(json.dumps(qgc))
    item = mission.items[1]
    assert (item.x, item.y, item.z) == (473905000, 85405000, 50.0)
    assert item.frame == m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and math.isnan(item.param4)


@pytest.mark.parametrize("text, message", [
    ("[]", "non-empty"),
    ("[[1]]", r"expected \[lat, lon\]"),
    ("{", "not JSON"),
    ("[[95, 0]]", "not a latitude/longitude"),
])
def test_bad_waypoint_files_say_why(tmp_path, text: str, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(m.MissionFormatError, match=message):
        m.load_waypoint_file(path, 30.0)


@pytest.mark.parametrize("suffix", [".json", ".plan"])
@pytest.mark.parametrize("text, message", [
    ("[" * 100_000, "nested too deeply"),
    ('[[' + "9" * 5000 + ', 0]]', "5,000 digits"),
    ('[[NaN, 0]]', "NaN is not a JSON value"),
])
def test_unreadable_mission_files_say_why(tmp_path, suffix: str, text: str,
                                          message: str) -> None:
    path = tmp_path / f"bad{suffix}"
    path.write_text(text)
    with pytest.raises(m.MissionFormatError, match=message):
        m.load_waypoint_file(path, 30.0)


def test_bad_plans_and_parameters_say_why() -> None:
    with pytest.raises(m.MissionFormatError, match="fileType"):
        m.plan_from_json('{"fileType": "Fence"}')
    survey = {"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem",
                                                          "complexItemType": "survey"}]}}
    with pytest.raises(m.MissionFormatError, match="survey"):
        m.plan_from_json(json.dumps(survey))
    with pytest.raises(m.MissionFormatError, match="altitude"):
        m.build_mission([(0.0, 0.0)], -5.0)
    with pytest.raises(m.MissionFormatError, match="end action"):
        m.build_mission([(0.0, 0.0)], 10.0, "crash")


def test_a_lap_becomes_a_do_jump_back_to_its_second_waypoint(tmp_path) -> None:
    """Way in (0,0) -> (100,0); lap (100,0) (100,80) (0,80) and back to (100,0); 3 laps."""
    points = [(0.0, 0.0), (100.0, 0.0), (100.0, 80.0), (0.0, 80.0), (100.0, 0.0)]
    mission = m.mission_from_path(points, FRAME, 20.0, "land", lap=(1, 3))
    kinds = [item.name for item in mission.items]
    assert kinds == ["WAYPOINT", "TAKEOFF", "WAYPOINT", "WAYPOINT", "WAYPOINT", "WAYPOINT",
                     "WAYPOINT", "DO_JUMP", "LAND"]
    jump = mission.items[7]
    assert (jump.frame, jump.param1, jump.param2) == (m.MAV_FRAME_MISSION, 4.0, 2.0)
    assert mission.loop == m.Loop(first=3, end=6, laps=3)  # item 6 closes each lap
    assert (mission.items[6].x, mission.items[6].y) == (mission.items[3].x, mission.items[3].y)
    forever = m.mission_from_path(points, FRAME, 20.0, "rtl", lap=(1, -1))
    assert forever.items[7].param2 == -1 and forever.loop.laps == -1
    once = m.mission_from_path(points, FRAME, 20.0, lap=(1, 1))
    assert once.items[7].param2 == 0 and once.loop.laps == 1
    m.save_plan(mission, tmp_path / "patrol.plan")  # the .plan export carries the jump
    exported = json.loads((tmp_path / "patrol.plan").read_text())["mission"]["items"]
    assert [(i["command"], i["frame"], i["params"][:2]) for i in exported
            if i["command"] == m.MAV_CMD_DO_JUMP] == [(m.MAV_CMD_DO_JUMP, m.MAV_FRAME_MISSION,
                                                      [4.0, 2.0])]
    assert m.load_waypoint_file(tmp_path / "patrol.plan", 20.0).loop == mission.loop


def test_a_do_jump_is_compared_by_target_and_repeats() -> None:
    jump = m.MissionItem(7, m.MAV_CMD_DO_JUMP, m.MAV_FRAME_MISSION, param1=4.0, param2=2.0)
    assert jump.same_as(m.MissionItem(7, m.MAV_CMD_DO_JUMP, m.MAV_FRAME_MISSION, param1=4.0,
                                      param2=2.0))
    assert not jump.same_as(m.MissionItem(7, m.MAV_CMD_DO_JUMP, m.MAV_FRAME_MISSION,
                                          param1=4.0, param2=1.0))


@pytest.mark.parametrize("lap, message", [
    ((1, 0), "laps must be -1"), ((1, -2), "laps must be -1"),
    ((3, 2), "a lap needs a waypoint between"),
])
def test_bad_laps_say_why(lap, message) -> None:
    points = [(0.0, 0.0), (100.0, 0.0), (100.0, 80.0), (0.0, 80.0), (100.0, 0.0)]
    with pytest.raises(m.MissionFormatError, match=message):
        m.mission_from_path(points, FRAME, 20.0, lap=lap)
