# Motor commands, one entry per joint in the order of `name` (Go2 joint names).
# Each motor applies tau = kp (q - q_meas) + kd (dq - dq_meas) + tau_ff, clamped to its limits.
std_msgs/Header header
string[] name
# Desired joint position, rad.
float64[] q
# Desired joint velocity, rad/s.
float64[] dq
# Position gain, N m / rad (>= 0).
float64[] kp
# Velocity gain, N m s / rad (>= 0).
float64[] kd
# Feed-forward torque, N m.
float64[] tau_ff
