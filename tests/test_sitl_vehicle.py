"""The SITL's flight model in-process: the limits it flies within and ArduCopter's mission and
mode semantics, checked on simulated time (no sockets, so these are exact and fast)."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drone_bridge.sitl_vehicle import FlightParams, MissionItem, Mode, Refused, Vehicle
from osm_map_server.geodesy import LocalFrame

HOME = (60.1699, 24.9384, 10.0)
FRAME = LocalFrame(*HOME)


def at(east: float, north: float, up: float, command: int = mavlink.MAV_CMD_NAV_WAYPOINT,
       **params: float) -> MissionItem:
    lat, lon, _ = FRAME.to_geodetic(east, north)
    return MissionItem(command, x=round(lat * 1e7), y=round(lon * 1e7), z=up, **params)


def takeoff(up: float) -> MissionItem:
    return MissionItem(mavlink.MAV_CMD_NAV_TAKEOFF, z=up)


def ready(**params) -> Vehicle:
    vehicle = Vehicle(HOME, FlightParams(**params))
    vehicle.step(vehicle.params.gps_delay + 0.1)
    return vehicle


def fly(vehicle: Vehicle, seconds: float, watch=None) -> list:
    """Step 0.1 s at a time; collect events (and call `watch` each step)."""
    events = []
    for _ in range(round(seconds * 10)):
        vehicle.step(0.1)
        events += vehicle.drain_events()
        if watch:
            watch(vehicle)
    return events


def reached(events) -> list[int]:
    return [e.value for e in events if e.kind == "reached"]


def start(vehicle: Vehicle, items: list[MissionItem]) -> None:
    vehicle.replace_mission([MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT)] + items)
    vehicle.set_mode(Mode.GUIDED)
    vehicle.arm()
    vehicle.start_mission()


def test_flies_within_speed_climb_and_acceleration_limits():
    vehicle = ready(cruise_speed=8.0, climb_rate=2.0, acceleration=2.0)
    start(vehicle, [takeoff(10), at(200, 0, 10), at(200, 150, 10),
                    MissionItem(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                                frame=mavlink.MAV_FRAME_MISSION)])
    peaks = {"speed": 0.0, "climb": 0.0, "accel": 0.0}

    def watch(v: Vehicle) -> None:
        peaks["speed"] = max(peaks["speed"], math.hypot(v.velocity[0], v.velocity[1]))
        peaks["climb"] = max(peaks["climb"], v.velocity[2])
        peaks["accel"] = max(peaks["accel"], math.hypot(v.accel[0], v.accel[1]))

    events = fly(vehicle, 300, watch)
    assert reached(events) == [1, 2, 3, 4]
    assert peaks["speed"] == pytest.approx(8.0, abs=0.01)
    assert peaks["climb"] <= 2.0 + 1e-9 and peaks["accel"] <= 2.0 + 1e-6
    assert vehicle.landed and not vehicle.armed and vehicle.mission_complete
    assert math.hypot(*vehicle.position[:2]) < 1.0  # RTL brought it home


def test_waypoint_hold_time_and_change_speed():
    vehicle = ready()
    start(vehicle, [takeoff(5), at(0, 30, 5, param1=20.0),
                    MissionItem(mavlink.MAV_CMD_DO_CHANGE_SPEED, frame=mavlink.MAV_FRAME_MISSION,
                                param2=3.0),
                    at(0, 90, 5)])
    events = fly(vehicle, 15)
    assert reached(events) == [1, 2]
    fly(vehicle, 10)
    assert vehicle.current == 2 and vehicle.speed == 10.0  # holding: 20 s from arrival
    peak = []
    fly(vehicle, 25, lambda v: peak.append(math.hypot(v.velocity[0], v.velocity[1])))
    assert vehicle.current == 4 and vehicle.speed == 3.0
    assert max(peak) == pytest.approx(3.0, abs=0.01)


def test_new_mission_in_flight_goes_on_at_the_same_index():
    vehicle = ready()
    start(vehicle, [takeoff(10), at(0, 100, 10), at(100, 100, 10)])
    assert reached(fly(vehicle, 10)) == [1]
    vehicle.replace_mission([MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT), takeoff(10),
                             at(-50, 0, 20), at(0, 0, 10, command=mavlink.MAV_CMD_NAV_LAND)])
    assert vehicle.current == 2
    events = fly(vehicle, 120)
    assert reached(events) == [2, 3]
    assert vehicle.landed and not vehicle.armed


def test_land_mode_on_the_ground_disarms_and_rtl_stays_put():
    vehicle = ready()
    vehicle.set_mode(Mode.GUIDED)
    vehicle.arm()
    vehicle.set_mode(Mode.RTL)
    fly(vehicle, 5)
    assert vehicle.landed and vehicle.position[2] == 0.0
    vehicle.set_mode(Mode.LAND)
    assert not vehicle.armed


def test_geofence_altitude_breach_and_forced_disarm():
    vehicle = ready(geofence_radius=500.0, geofence_altitude=20.0, fence_enabled=True)
    vehicle.set_mode(Mode.GUIDED)
    vehicle.arm()
    vehicle.takeoff(30.0)
    events = fly(vehicle, 20)
    assert any(e.kind == "text" and "Fence breached: altitude" in e.value[1] for e in events)
    assert vehicle.mode == Mode.RTL
    with pytest.raises(Refused) as refused:
        vehicle.disarm()
    assert "flying" in refused.value.reason
    vehicle.disarm(force=True)
    assert vehicle.landed and not vehicle.armed


def test_battery_drains_with_flight():
    vehicle = ready(battery_capacity=1000.0)
    vehicle.set_mode(Mode.GUIDED)
    vehicle.arm()
    vehicle.takeoff(10.0)
    fly(vehicle, 60)
    used = 100.0 - vehicle.battery_remaining
    assert 20.0 < used < 30.0  # about 14 A for a minute from 1000 mAh
    assert 14.0 < vehicle.battery_voltage < 16.8


def jump(target: int, repeats: int) -> MissionItem:
    return MissionItem(mavlink.MAV_CMD_DO_JUMP, frame=mavlink.MAV_FRAME_MISSION,
                       param1=float(target), param2=float(repeats))


def test_do_jump_repeats_as_ardupilot_counts_them():
    """Items: 1 take-off, 2-4 a lap (4 back at 2's place), 5 DO_JUMP to 3 twice, 6 land: the
    lap's items 3 and 4 are flown three times, then the mission goes on past the jump."""
    vehicle = ready()
    start(vehicle, [takeoff(10), at(40, 0, 10), at(40, 40, 10), at(40, 0, 10), jump(3, 2),
                    at(0, 0, 0, mavlink.MAV_CMD_NAV_LAND)])
    events = fly(vehicle, 200)
    assert reached(events) == [1, 2, 3, 4, 3, 4, 3, 4, 6]
    texts = [e.value[1] for e in events if e.kind == "text"]
    assert "Mission: 5 Jump 1/2" in texts and "Mission: 5 Jump 2/2" in texts
    assert not any("Jump 3/2" in t for t in texts)
    assert vehicle.mission_complete and not vehicle.armed
    # a restarted mission counts its jumps from zero again (AP_Mission::start resets them)
    vehicle.set_mode(Mode.GUIDED)
    vehicle.arm()
    vehicle.start_mission()
    assert reached(fly(vehicle, 200)) == [1, 2, 3, 4, 3, 4, 3, 4, 6]


def test_do_jump_forever_and_bad_targets():
    vehicle = ready()
    start(vehicle, [takeoff(10), at(40, 0, 10), at(40, 40, 10), jump(2, -1),
                    at(0, 0, 0, mavlink.MAV_CMD_NAV_LAND)])
    events = fly(vehicle, 300)
    assert reached(events)[:7] == [1, 2, 3, 2, 3, 2, 3]  # until stopped: never the land
    assert 5 not in reached(events) and vehicle.mission_running
    vehicle = ready()  # a target past the mission's end ends the mission there
    start(vehicle, [takeoff(10), at(40, 0, 10), jump(9, 1), at(0, 0, 0)])
    assert reached(fly(vehicle, 100)) == [1, 2] and vehicle.mission_complete
    vehicle = ready()  # a jump to itself never reaches a navigation item: it ends too
    start(vehicle, [takeoff(10), at(40, 0, 10), jump(3, -1), at(0, 0, 0)])
    assert reached(fly(vehicle, 100)) == [1, 2] and vehicle.mission_complete
