"""Conversions between ROS messages and numpy (imports message types, not rclpy nodes).

Shared by every node so that stamps, frames and units are converted in one place.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Accel, AccelStamped
from nav_msgs.msg import Odometry

from rtl_common.geometry import quat_to_matrix
from rtl_common.sync import stamp_parts


def stamp_of(t: float) -> Time:
    """ROS time of ``t`` seconds, rounded to the nanosecond."""
    sec, nanosec = stamp_parts(t)
    return Time(sec=sec, nanosec=nanosec)


def seconds_of(stamp: Time) -> float:
    """Seconds of a ROS time (``rtl_common.sync.wire_time`` gives the same without ROS)."""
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


ATTITUDE_STALE_INDEX = 21   # /state/odom pose covariance (roll, roll): -1 = the attitude is stale (no IMU)


def attitude_stale(msg: Odometry) -> bool:
    """True when the estimator flagged this odometry's attitude stale (a negative roll variance)."""
    cov = msg.pose.covariance
    return len(cov) > ATTITUDE_STALE_INDEX and float(cov[ATTITUDE_STALE_INDEX]) < 0.0


def odom_arrays(msg: Odometry) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(position (3) m, quat_wxyz (4), v_world (3) m/s, w_body (3) rad/s) from an Odometry whose
    twist is in the child (base) frame, as REP-105 and nav_msgs say."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    quat = np.array([q.w, q.x, q.y, q.z])
    rot = quat_to_matrix(quat)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    v_body = np.array([lin.x, lin.y, lin.z])
    return np.array([p.x, p.y, p.z]), quat, rot @ v_body, np.array([ang.x, ang.y, ang.z])


def cloud_to_points(msg) -> np.ndarray:
    """(N, 3) float32 xyz from a PointCloud2 with float32 x, y, z at offsets 0, 4, 8."""
    if msg.point_step < 12 or len(msg.data) < msg.width * msg.height * msg.point_step:
        return np.zeros((0, 3), np.float32)
    raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(-1, msg.point_step)
    return np.ascontiguousarray(raw[:, :12]).view(np.float32).reshape(-1, 3)


def points_to_cloud(points: np.ndarray, t: float, frame: str):
    """PointCloud2 (xyz float32, unorganised) of (N, 3) points."""
    import array

    from sensor_msgs.msg import PointCloud2, PointField

    pts = np.ascontiguousarray(points, dtype=np.float32)
    msg = PointCloud2(height=1, width=len(pts), is_bigendian=False, point_step=12, row_step=12 * len(pts),
                      is_dense=True,
                      fields=[PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                              for i, n in enumerate("xyz")])
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = frame
    msg.data = array.array("B", pts.tobytes())
    return msg


def odometry(t: float, position, quat_wxyz, v_world, w_body, frame: str = "odom",
             child: str = "base_link") -> Odometry:
    """Odometry with the twist in the child frame (v_world rotated into the body)."""
    msg = Odometry()
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = frame
    msg.child_frame_id = child
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.w, q.x, q.y, q.z = (float(v) for v in quat_wxyz)
    v_body = quat_to_matrix(quat_wxyz).T @ np.asarray(v_world, dtype=float)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = (float(v) for v in v_body)
    ang.x, ang.y, ang.z = (float(v) for v in w_body)
    return msg
