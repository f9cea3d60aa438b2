"""State estimation (Kalman filter over IMU and leg kinematics) and point clouds in the world frame."""
