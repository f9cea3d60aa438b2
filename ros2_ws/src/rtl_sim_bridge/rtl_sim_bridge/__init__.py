"""MuJoCo Go2 in a wild world, bridged to ROS 2 topics (clock, IMU, joints, contacts, depth points)."""
