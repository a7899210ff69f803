"""Which flight stack drone-sitl plays, as a ground station sees it: ArduCopter (the default:
ArduCopter's mode numbers, home as mission item 0) or PX4 (`--autopilot px4`: PX4's packed
main/sub custom modes, missions numbered from their first item, a mission started by arming
and switching to AUTO.MISSION, an uploaded geofence enforced without DO_FENCE_ENABLE).

The flight model keeps one set of modes (sitl_vehicle.Mode) and ArduPilot's numbering
internally; a personality translates at the MAVLink boundary.
"""
from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drone_bridge.sitl_vehicle import Mode, Refused

AUTO = 4  # PX4's AUTO main mode; its sub modes below
PX4_MODES = {Mode.STABILIZE: (1, 0), Mode.LOITER: (3, 0), Mode.GUIDED: (AUTO, 3),
             Mode.AUTO: (AUTO, 4), Mode.RTL: (AUTO, 5), Mode.LAND: (AUTO, 6)}
PX4_ALIASES = {Mode.BRAKE: Mode.GUIDED}  # a fence "hold" shows as AUTO.LOITER on PX4


@dataclass(frozen=True)
class Personality:
    name: str
    mav_autopilot: int
    banner: str
    seq_offset: int  # protocol seq = internal seq - seq_offset (PX4 has no home item 0)
    starts_mission_on_ground: bool  # armed on the ground, AUTO takes off (PX4)
    fence_on_upload: bool  # an uploaded geofence is enforced at once (PX4's GF_ACTION)

    def custom_mode(self, mode: Mode) -> int:
        if self.mav_autopilot != mavlink.MAV_AUTOPILOT_PX4:
            return int(mode)
        main, sub = PX4_MODES[PX4_ALIASES.get(mode, mode)]
        return (main << 16) | (sub << 24)

    def mode_from_command(self, params: list[float]) -> Mode:
        """The mode MAV_CMD_DO_SET_MODE asks for (param2 = ArduPilot's number, or PX4's main
        mode with param3 its sub mode)."""
        if self.mav_autopilot != mavlink.MAV_AUTOPILOT_PX4:
            return self._ardupilot_mode(int(params[1]))
        return self._px4_mode(int(params[1]), int(params[2]))

    def mode_from_custom(self, custom_mode: int) -> Mode:
        """The mode a SET_MODE message's custom_mode asks for."""
        if self.mav_autopilot != mavlink.MAV_AUTOPILOT_PX4:
            return self._ardupilot_mode(custom_mode)
        return self._px4_mode((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)

    @staticmethod
    def _ardupilot_mode(number: int) -> Mode:
        try:
            return Mode(number)
        except ValueError:
            raise Refused(f"Mode change: mode {number} is not simulated") from None

    @staticmethod
    def _px4_mode(main: int, sub: int) -> Mode:
        for mode, packed in PX4_MODES.items():
            if packed == (main, sub if main == AUTO else 0):
                return mode
        raise Refused(f"Mode change: PX4 mode {main}/{sub} is not simulated")


ARDUCOPTER = Personality("ardupilot", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                         "ArduCopter V4.5.0 (drone-sitl)", 0, False, False)
PX4 = Personality("px4", mavlink.MAV_AUTOPILOT_PX4, "PX4 v1.15.0 (drone-sitl)", 1, True, True)
PERSONALITIES = {p.name: p for p in (ARDUCOPTER, PX4)}
