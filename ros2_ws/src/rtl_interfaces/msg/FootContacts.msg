# Per-foot contact state, in the order of `names` (FR, FL, RR, RL).
std_msgs/Header header
string[] names
bool[] in_contact
# Normal contact force on each foot, N (>= 0).
float64[] normal_force
