"""What the SITL streams: HEARTBEAT and the telemetry messages an ArduCopter sends, each on its own
schedule (wall-clock periods; the fast position group is scaled with the speedup so a GCS sees the
same track density, capped at 25 Hz), changeable with SET_MESSAGE_INTERVAL and available once with
REQUEST_MESSAGE.
"""
from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drone_bridge.sitl_personality import ARDUCOPTER, Personality
from drone_bridge.sitl_vehicle import Mode, Vehicle

SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY)
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
# "4.5.0 official", as ArduPilot packs it
FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (0 << 8) | 255


def default_periods(speedup: float) -> dict[int, float]:
    """Seconds between sends of each streamed message id, for this speedup."""
    fast = min(0.25, max(0.04, 0.25 / speedup))
    slow = min(1.0, max(0.2, 1.0 / speedup))
    return {
        mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
        mavlink.MAVLINK_MSG_ID_SYS_STATUS: slow,
        mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: slow,
        mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: slow,
        mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: slow,
        mavlink.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: fast,
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: fast,
        mavlink.MAVLINK_MSG_ID_ATTITUDE: fast,
    }


class Telemetry:
    """Sends the vehicle's state through `mav` when each message falls due."""

    def __init__(self, mav: mavlink.MAVLink, vehicle: Callable[[], Vehicle], speedup: float,
                 personality: Personality = ARDUCOPTER):
        self.mav = mav
        self.personality = personality
        self.vehicle = vehicle  # a getter: the vehicle object is replaced on reboot
        self.defaults = default_periods(speedup)
        self.periods = dict(self.defaults)
        self.next_due: dict[int, float] = {}
        self._senders: dict[int, Callable[[Vehicle], None]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw_int,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position_int,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._local_position_ned,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
        }

    def restart(self) -> None:
        """Everything falls due at once (boot), with the default rates."""
        self.periods = dict(self.defaults)
        self.next_due.clear()

    def knows(self, msg_id: int) -> bool:
        return msg_id in self._senders

    def send_due(self, now: float) -> None:
        for msg_id, period in self.periods.items():
            if period > 0 and now >= self.next_due.get(msg_id, 0.0):
                self.next_due[msg_id] = now + period
                self.send(msg_id)

    def send(self, msg_id: int) -> None:
        self._senders[msg_id](self.vehicle())

    def set_interval(self, msg_id: int, interval_us: float) -> None:
        """SET_MESSAGE_INTERVAL semantics: -1 stops, 0 restores the default, else microseconds."""
        if interval_us < 0:
            self.periods[msg_id] = 0.0
        elif interval_us == 0:
            self.periods[msg_id] = self.defaults.get(msg_id, 0.0)
        else:
            self.periods[msg_id] = interval_us / 1e6
        self.next_due.pop(msg_id, None)

    def next_wakeup(self) -> float:
        due = [self.next_due.get(i, 0.0) for i, p in self.periods.items() if p > 0]
        return min(due, default=math.inf)

    # ----- the messages -----
    def _heartbeat(self, v: Vehicle) -> None:
        base = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED)
        if v.mode in (Mode.AUTO, Mode.GUIDED, Mode.RTL):
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if v.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        state = mavlink.MAV_STATE_ACTIVE if v.armed else mavlink.MAV_STATE_STANDBY
        self.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, self.personality.mav_autopilot,
                                base, self.personality.custom_mode(v.mode), state)

    def _sys_status(self, v: Vehicle) -> None:
        """Sensors present, enabled and healthy; the geofence bit as ArduPilot sets it: present
        while a fence is configured, enabled while fences are on, healthy unless breached."""
        present, enabled = SENSORS, SENSORS
        healthy = SENSORS if v.has_position else SENSORS & ~mavlink.MAV_SYS_STATUS_SENSOR_GPS
        fence = mavlink.MAV_SYS_STATUS_GEOFENCE
        if v.fence_present:
            present |= fence
        if v.fence_enabled:
            enabled |= fence
        if v.fence_healthy:
            healthy |= fence
        self.mav.sys_status_send(present, enabled, healthy, 200, round(v.battery_voltage * 1000),
                                 round(v.battery_current * 100), round(v.battery_remaining),
                                 0, 0, 0, 0, 0, 0)

    def _gps_raw_int(self, v: Vehicle) -> None:
        fixed = v.has_position
        lat, lon, alt = v.geodetic if fixed else (0.0, 0.0, 0.0)
        ground_speed = math.hypot(v.velocity[0], v.velocity[1])
        course = math.degrees(math.atan2(v.velocity[0], v.velocity[1])) % 360.0
        self.mav.gps_raw_int_send(
            round(v.time * 1e6),
            mavlink.GPS_FIX_TYPE_3D_FIX if fixed else mavlink.GPS_FIX_TYPE_NO_FIX,
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            121 if fixed else 9999, 200 if fixed else 9999, round(ground_speed * 100),
            round(course * 100), 10 if fixed else 0,
            h_acc=300 if fixed else 0, v_acc=500 if fixed else 0)  # mm, 1 sigma

    def _extended_sys_state(self, v: Vehicle) -> None:
        self.mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED, v.landed_state)

    def _mission_current(self, v: Vehicle) -> None:
        if len(v.mission) < 2:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif v.mission_complete:
            state = mavlink.MISSION_STATE_COMPLETE
        elif v.mission_running:
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED
        seq = max(0, v.current - self.personality.seq_offset)
        self.mav.mission_current_send(seq, len(v.mission) - 1, state,
                                      1 if v.mode == Mode.AUTO else 0)

    def _home_position(self, v: Vehicle) -> None:
        if not v.has_position:
            return  # ArduPilot has no home before its first fix
        lat, lon, alt = v.home
        self.mav.home_position_send(round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
                                    0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                    round(v.time * 1e6))

    def _global_position_int(self, v: Vehicle) -> None:
        if not v.has_position:
            return
        lat, lon, alt = v.geodetic
        ve, vn, vu = v.velocity
        self.mav.global_position_int_send(
            round(v.time * 1000), round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            round(v.position[2] * 1000), round(vn * 100), round(ve * 100), round(-vu * 100),
            round(math.degrees(v.yaw) % 360.0 * 100) % 36000)

    def _local_position_ned(self, v: Vehicle) -> None:
        if not v.has_position:
            return
        e, n, u = v.position
        ve, vn, vu = v.velocity
        self.mav.local_position_ned_send(round(v.time * 1000), n, e, -u, vn, ve, -vu)

    def _attitude(self, v: Vehicle) -> None:
        roll, pitch, yaw = v.attitude
        self.mav.attitude_send(round(v.time * 1000), roll, pitch,
                               math.atan2(math.sin(yaw), math.cos(yaw)), 0.0, 0.0, 0.0)

    def _autopilot_version(self, v: Vehicle) -> None:
        self.mav.autopilot_version_send(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8,
                                        [0] * 8, [0] * 8, 0, 0, 0)
