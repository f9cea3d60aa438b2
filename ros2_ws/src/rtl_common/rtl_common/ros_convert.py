"""Conversions between ROS messages and numpy (imports message types, not rclpy nodes).

Shared by every node so that stamps, frames and units are converted in one place.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Accel, AccelStamped
from nav_msgs.msg import Odometry


def stamp_of(t: float) -> Time:
    """ROS time of ``t`` seconds, rounded to the nanosecond."""
    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def seconds_of(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def accel_to_array(msg: Accel) -> np.ndarray:
    """[a_v (m/s^2), a_w (rad/s^2)] (6,) from a geometry_msgs/Accel."""
    return np.array([msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y, msg.angular.z])


def array_to_accel(a: np.ndarray) -> Accel:
    msg = Accel()
    msg.linear.x, msg.linear.y, msg.linear.z = (float(v) for v in a[:3])
    msg.angular.x, msg.angular.y, msg.angular.z = (float(v) for v in a[3:6])
    return msg


def accel_stamped(a: np.ndarray, t: float, frame: str = "base_link") -> AccelStamped:
    msg = AccelStamped(accel=array_to_accel(a))
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = frame
    return msg


def odom_arrays(msg: Odometry) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(position (3) m, quat_wxyz (4), v_world (3) m/s, w_body (3) rad/s) from an Odometry whose
    twist is in the child (base) frame, as REP-105 and nav_msgs say."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    quat = np.array([q.w, q.x, q.y, q.z])
    w, x, y, z = quat
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    v_body = np.array([lin.x, lin.y, lin.z])
    return np.array([p.x, p.y, p.z]), quat, rot @ v_body, np.array([ang.x, ang.y, ang.z])
