# The bridge's mission state: /mission/status as a typed message, with the keys of
# drone_bridge.interfaces.MISSION_STATUS_KEYS.
string STATE_IDLE="idle"
string STATE_WAITING_FOR_MAP="waiting_for_map"
string STATE_WAITING_FOR_LINK="waiting_for_link"
string STATE_UPLOADING="uploading"
string STATE_STARTING="starting"
string STATE_FLYING="flying"
string STATE_LINK_LOST="link_lost"
string STATE_DONE="done"
string STATE_FAILED="failed"
string STATE_REPLACED="replaced"
string STATE_ABORTED="aborted"
int32 LAPS_FOREVER=-1

string id                     # the plan being flown, or empty
string state                  # one of the STATE_ values
int32 current_item            # the vehicle's current mission item, or -1
int32[] items_reached         # mission items reached, in order
int32 total                   # mission items, home (item 0) included
int32 waypoints               # NAV_WAYPOINT items
string[] landmarks_reached    # landmark waypoints reached, in order
int32 lap                     # a looping mission's lap being flown (0 on the way to it), or -1
int32 laps                    # laps a looping mission flies (LAPS_FOREVER: until stopped);
                              # -1 too without a loop (lap -1 tells which)
bool done                     # every item flown
string error                  # why it failed or was aborted, what a link_lost outage is, or empty
string plan_file              # the .plan file the mission was exported to, or empty
int32 fence_items             # fence items (avoid-clause polygon vertices) put on the vehicle
