"""Entry script: starts the whole node graph (ROS launch is not available here).

This first version provides the ROS process environment every process of the graph shares.
"""
from __future__ import annotations

import os
import random
from pathlib import Path

ROOT = Path(__file__).resolve().parent
FASTDDS_PROFILE = ROOT / "config" / "fastdds.xml"


def pick_domain_id() -> int:
    """A ROS_DOMAIN_ID of this run's own (1-101), so concurrent runs never see each other."""
    return random.SystemRandom().randint(1, 101)


def ros_environment(domain_id: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Process environment for one graph: its domain, discovery limited to this host, the
    Fast DDS profile with short announcement periods, and the Fast DDS RMW."""
    env = dict(os.environ if base is None else base)
    env.update({
        "ROS_DOMAIN_ID": str(domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "FASTDDS_DEFAULT_PROFILES_FILE": str(FASTDDS_PROFILE),
        "PYTHONUNBUFFERED": "1",
    })
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    return env
