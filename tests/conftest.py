"""Test-run set-up: every process of this run shares one ROS domain of its own, limited to
this host, so concurrent runs never see each other and no traffic leaves the machine."""
from __future__ import annotations

import os

import bringup

os.environ.update(bringup.ros_environment(bringup.pick_domain_id()))

pytest_plugins = ["ros_graph"]  # the spawn and ros_node fixtures
