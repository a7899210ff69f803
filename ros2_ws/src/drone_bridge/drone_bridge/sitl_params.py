"""The SITL's parameters: a small ArduCopter-named set, in ArduCopter's units and defaults,
served with the MAVLink parameter protocol (PARAM_REQUEST_LIST / _READ / PARAM_SET, answered
with PARAM_VALUE) and each one wired to the flight model's FlightParams, so that setting it
changes how the vehicle flies, as on ArduCopter (WPNAV_SPEED 500 = 5 m/s cruise).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drone_bridge.sitl_vehicle import FlightParams

REAL32, INT8, INT16, INT32 = (mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT8,
                              mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT32)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its FlightParams field and how many parameter units make one of the
    field's (WPNAV_SPEED is cm/s, cruise_speed m/s: scale 100)."""

    name: str
    field: str
    mav_type: int
    low: float
    high: float
    scale: float = 1.0


SPECS = (
    ParamSpec("WPNAV_SPEED", "cruise_speed", REAL32, 10, 2000, 100),
    ParamSpec("WPNAV_SPEED_UP", "climb_rate", REAL32, 10, 1000, 100),
    ParamSpec("WPNAV_SPEED_DN", "descent_rate", REAL32, 10, 500, 100),
    ParamSpec("WPNAV_ACCEL", "acceleration", REAL32, 50, 500, 100),
    ParamSpec("WPNAV_RADIUS", "acceptance_radius", REAL32, 5, 1000, 100),
    ParamSpec("LAND_SPEED", "land_speed", INT16, 30, 200, 100),
    ParamSpec("RTL_ALT", "rtl_altitude", INT32, 200, 300000, 100),
    ParamSpec("BATT_CAPACITY", "battery_capacity", INT32, 1, 1000000),
    ParamSpec("DISARM_DELAY", "disarm_delay", INT8, 0, 127),
    ParamSpec("ARMING_CHECK", "arming_check", INT32, 0, 2**31 - 1),
    ParamSpec("FENCE_ENABLE", "fence_enabled", INT8, 0, 1),
    ParamSpec("FENCE_TYPE", "fence_type", INT8, 0, 15),
    ParamSpec("FENCE_ACTION", "fence_action", INT8, 0, 6),
    ParamSpec("FENCE_RADIUS", "geofence_radius", REAL32, 30, 10000),
    ParamSpec("FENCE_ALT_MAX", "geofence_altitude", REAL32, 10, 1000),
    ParamSpec("FENCE_MARGIN", "fence_margin", REAL32, 1, 10),
)
BY_NAME = {spec.name: spec for spec in SPECS}


class ParamStore:
    """Parameter values by name, in a fixed order (PARAM_VALUE's param_index)."""

    def __init__(self, flight: FlightParams, sysid: int):
        self.sysid = sysid
        self.values = {spec.name: float(getattr(flight, spec.field)) * spec.scale
                       for spec in SPECS}
        self.values["SYSID_THISMAV"] = float(sysid)  # read-only here: one system id a run

    @property
    def names(self) -> list[str]:
        return list(self.values)

    def mav_type(self, name: str) -> int:
        return BY_NAME[name].mav_type if name in BY_NAME else INT16

    def set(self, name: str, value: float) -> str | None:
        """Set a parameter; the reason it was not set, or None. As ArduPilot does, NaN and
        infinity are ignored, integer types are rounded and values are kept to their range."""
        spec = BY_NAME.get(name)
        if spec is None:
            return f"unknown parameter {name!r}" if name not in self.values \
                else f"{name} is read-only"
        if not math.isfinite(value):
            return f"{name}: {value} is not a number"
        if spec.mav_type != REAL32:
            value = float(round(value))
        self.values[name] = min(spec.high, max(spec.low, value))
        return None

    def flight(self, base: FlightParams) -> FlightParams:
        """`base` with every wired field taken from the parameters."""
        changes = {}
        for spec in SPECS:
            kind = type(getattr(base, spec.field))
            changes[spec.field] = kind(self.values[spec.name] / spec.scale)
        return dataclasses.replace(base, **changes)


def parse_assignment(text: str) -> tuple[str, float]:
    """NAME=VALUE from the command line; ValueError naming the problem."""
    name, sep, value = text.partition("=")
    name = name.strip().upper()
    if not sep or name not in BY_NAME:
        raise ValueError(f"expected NAME=VALUE with NAME one of {', '.join(BY_NAME)}, "
                         f"not {text!r}")
    return name, float(value)
