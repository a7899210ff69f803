"""Plans to MAVLink missions over the mission protocol, vehicle telemetry to ROS, and a MAVLink 2
SITL quadrotor."""
