"""Rotations (ROS-free): quaternions are (w, x, y, z), body -> world; Euler angles ZYX (roll, pitch, yaw)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def quat_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix (3, 3), body -> world, of a quaternion (w, x, y, z); normalised here."""
    w, x, y, z = (float(v) for v in q)
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n if n > 0.0 else 0.0
    return np.array([[1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
                     [s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)],
                     [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)]])


def quat_to_rpy(q: Sequence[float]) -> np.ndarray:
    """(roll, pitch, yaw) in rad of a unit quaternion (w, x, y, z), ZYX convention."""
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def rot_z(yaw: float) -> np.ndarray:
    """Rotation about z by ``yaw`` (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

