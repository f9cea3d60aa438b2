# Tracking error e = s - s_d of the 10-dim locomotion state
# s = [h, roll, pitch, yaw, vx, vy, vz, wx, wy, wz]
# (m, rad; velocities vx..vz (m/s) and wx..wz (rad/s) in the heading frame: world rotated by yaw).
std_msgs/Header header
float64[10] s
float64[10] s_d
float64[10] e
