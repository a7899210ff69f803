# The planner's answer to one task: /plan/result as a typed message, with the keys of
# ltl_planner_node.interfaces.RESULT_KEYS.
string id                          # the instruction id, or "task-<n>"
string postfix                     # the task as received
string infix                       # the formula in infix, or empty when malformed
string[] landmarks                 # landmark cells along the plan, in order
int32[] cells                      # the plan's cells, start first
float64 cost                       # metres along the plan (NaN on an error)
int32 start                        # the start cell, or -1 when there was no map
builtin_interfaces/Time stamp      # the header stamp of the matching /plan/path
string error                       # why there is no plan, or empty
bool superseded                    # true in the notice that a newer plan replaced this one
string SEMANTICS_FINITE="finite"    # LTLf: a path, flown once
string SEMANTICS_INFINITE="infinite"  # a recurrence: a lasso whose cycle is flown again and again
string semantics                   # one of the SEMANTICS_ values, or empty when malformed
int32[] cycle                      # one lap of a lasso, starting at cells[-1]; empty for a path
string[] cycle_landmarks           # landmark cells along the lap, in order
float64 cycle_cost                 # metres of one lap back to its first cell (NaN: no cycle)
bool optimal                       # false when the deadline cut the search after a lasso was found
