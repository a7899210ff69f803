"""Which autopilot flies the vehicle, read from its HEARTBEAT, and what that means for a ground
station: the flight-mode names and numbers, the modes used to hold, fly the mission, return and
land, and whether mission item 0 is home.

- ArduPilot (copter): `custom_mode` is the mode number (STABILIZE 0, AUTO 3, GUIDED 4, ...);
  item 0 of a mission is home, overwritten by the vehicle; take-off is GUIDED, arm,
  MAV_CMD_NAV_TAKEOFF, then AUTO.
- PX4: `custom_mode` packs a main mode (bits 16-23) and a sub mode (bits 24-31), named as
  QGroundControl names them (AUTO.MISSION, AUTO.LOITER, AUTO.RTL, AUTO.LAND, POSCTL, ...);
  item 0 is the first mission item; take-off is arm, then AUTO.MISSION (the mission's
  NAV_TAKEOFF lifts off), as MAVSDK's start_mission does.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

# PX4's main modes and the AUTO sub modes (px4_custom_mode.h), with QGroundControl's names.
_PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
             8: "RATTITUDE"}
_PX4_AUTO = {1: "AUTO.READY", 2: "AUTO.TAKEOFF", 3: "AUTO.LOITER", 4: "AUTO.MISSION",
             5: "AUTO.RTL", 6: "AUTO.LAND", 8: "AUTO.FOLLOW_TARGET", 9: "AUTO.PRECLAND"}
PX4_AUTO_MAIN_MODE = 4


@dataclass(frozen=True)
class Autopilot:
    """A flight stack as a ground station sees it."""

    name: str
    mav_autopilot: int  # MAV_AUTOPILOT, also QGroundControl's .plan firmwareType
    modes: dict[str, tuple[float, float]]  # name -> MAV_CMD_DO_SET_MODE param2, param3
    hold: str  # stop and hover where it is (a mission change, an abort)
    mission: str
    rtl: str
    land: str
    home_is_item_0: bool
    takeoff_in_hold: bool  # True: take off with MAV_CMD_NAV_TAKEOFF in `hold` (ArduPilot)

    def mode_name(self, custom_mode: int) -> str:
        """The name of a HEARTBEAT custom_mode."""
        for name, (main, sub) in self.modes.items():
            if self._packed(main, sub) == custom_mode:
                return name
        return f"Mode({custom_mode})"

    def mode_params(self, name: str) -> tuple[float, float, float]:
        """MAV_CMD_DO_SET_MODE param1-3 for a mode name; KeyError names the known ones."""
        if name not in self.modes:
            raise KeyError(f"mode {name} is not known for {self.name} "
                           f"(modes: {', '.join(sorted(self.modes))})")
        main, sub = self.modes[name]
        return float(CUSTOM), main, sub

    def _packed(self, main: float, sub: float) -> int:
        if self.mav_autopilot == mavlink.MAV_AUTOPILOT_PX4:
            return (int(main) << 16) | (int(sub) << 24)
        return int(main)


ARDUPILOT = Autopilot(
    "ArduPilot", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    {name: (float(number), 0.0) for number, name in mavutil.mode_mapping_acm.items()},
    hold="GUIDED", mission="AUTO", rtl="RTL", land="LAND", home_is_item_0=True,
    takeoff_in_hold=True)

PX4 = Autopilot(
    "PX4", mavlink.MAV_AUTOPILOT_PX4,
    {**{name: (float(main), 0.0) for main, name in _PX4_MAIN.items()},
     **{name: (float(PX4_AUTO_MAIN_MODE), float(sub)) for sub, name in _PX4_AUTO.items()}},
    hold="AUTO.LOITER", mission="AUTO.MISSION", rtl="AUTO.RTL", land="AUTO.LAND",
    home_is_item_0=False, takeoff_in_hold=False)

AUTOPILOTS = {ARDUPILOT.mav_autopilot: ARDUPILOT, PX4.mav_autopilot: PX4}


def autopilot_of(heartbeat: mavutil.mavlink.MAVLink_heartbeat_message) -> Autopilot:
    """The autopilot a HEARTBEAT comes from; anything else is treated as ArduPilot, the
    convention most other MAVLink flight stacks follow."""
    return AUTOPILOTS.get(heartbeat.autopilot, ARDUPILOT)
