# Parameters of every process of the graph for the embedded default environment, Helsinki.
# `nodes` become a ROS 2 parameters file (one section per node); `sitl` become drone-sitl flags.
# The environment name is put into map_server and parser by bringup.py from --env.
sitl:
  speedup: 5.0          # simulated seconds per wall-clock second
  cruise_speed: 10.0    # m/s
nodes:
  map_server: {}
  parser:
    beam_size: 20
  planner:
    map_timeout: 30.0
  bridge:
    altitude: 40.0
    end_action: land
