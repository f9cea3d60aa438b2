# Tracking error e = s - s_d of the 10-dim locomotion state
# s = [h, roll, pitch, yaw, vx, vy, vz, wx, wy, wz]
# (m, rad, m/s in the heading frame, rad/s in the body frame).
std_msgs/Header header
float64[10] s
float64[10] s_d
float64[10] e
