# Navigation progress and planner status, once per re-plan.
std_msgs/Header header
# Index of the current goal waypoint (0-based); equals `total` when all are reached.
uint32 waypoint_index
uint32 reached
uint32 total
bool done
# "ok", "done", "unreachable", "blocked", "escaping", "goal_snapped", ...
string status
string reason
float64 goal_x
float64 goal_y
# Straight-line distance from the robot to the current goal, m.
float64 distance_to_goal
