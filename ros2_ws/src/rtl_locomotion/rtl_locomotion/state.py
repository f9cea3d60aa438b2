"""Robot state, desired state and tracking error (REFERENCE §1), ROS-free.

Frames: world (z up); body (the trunk, x forward); heading = world rotated by yaw only.
State vector ``s = [h, roll, pitch, yaw, vx, vy, vz, wx, wy, wz]`` (10): h is the base height
above the ground under the robot (m), roll/pitch/yaw ZYX Euler angles (rad), linear (m/s) and
angular (rad/s) velocities expressed in the heading frame.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rtl_common import tracking
from rtl_common.geometry import quat_to_matrix, quat_to_rpy, rot_z  # also re-exported from here
from rtl_common.tracking import (I_H, I_PITCH, I_ROLL, I_VX, I_VY, I_VZ, I_WX, I_WY, I_WZ, I_YAW,  # noqa: F401
                                 STATE_DIM, tracking_error)
from rtl_locomotion.locomotion_config import LocomotionConfig


@dataclass
class RobotState:
    """Estimated base state (what the controller sees)."""

    stamp: float                 # s
    position: np.ndarray         # (3,) world, m
    height: float                # base height above the ground under the robot, m
    quat_wxyz: np.ndarray        # (4,) base orientation (body -> world)
    rpy: np.ndarray              # (3,) roll, pitch, yaw, rad (ZYX)
    v_world: np.ndarray          # (3,) base linear velocity, world frame, m/s
    w_body: np.ndarray           # (3,) base angular velocity, body frame, rad/s

    @property
    def rotation(self) -> np.ndarray:
        """Body -> world rotation matrix."""
        return quat_to_matrix(self.quat_wxyz)

    @property
    def yaw(self) -> float:
        return float(self.rpy[2])

    @property
    def heading_rotation(self) -> np.ndarray:
        """Heading -> world rotation (yaw only)."""
        return rot_z(self.yaw)

    @property
    def v_heading(self) -> np.ndarray:
        """Linear velocity in the heading frame (world velocity rotated by -yaw), m/s."""
        return self.heading_rotation.T @ np.asarray(self.v_world, dtype=float)

    @property
    def w_heading(self) -> np.ndarray:
        """Angular velocity in the heading frame, rad/s."""
        return self.heading_rotation.T @ (self.rotation @ np.asarray(self.w_body, dtype=float))

    @property
    def s(self) -> np.ndarray:
        """The 10-vector [h, roll, pitch, yaw, vx, vy, vz, wx, wy, wz] (velocities in the heading frame)."""
        return np.concatenate(([self.height], self.rpy, self.v_heading, self.w_heading))

    @classmethod
    def from_ground_truth(cls, gt: Any) -> "RobotState":
        """From ``Simulator.ground_truth()`` (privileged: tests and metrics only)."""
        quat = np.asarray(gt.quat_wxyz, dtype=float).copy()
        return cls(stamp=float(gt.stamp), position=np.asarray(gt.pos, dtype=float).copy(), height=float(gt.height),
                   quat_wxyz=quat, rpy=quat_to_rpy(quat), v_world=np.asarray(gt.lin_vel_world, dtype=float).copy(),
                   w_body=np.asarray(gt.ang_vel_body, dtype=float).copy())


def desired_state(vx_ref: float, wz_ref: float, cfg: LocomotionConfig) -> np.ndarray:
    """s_d: h = cfg.desired.height, vx = vx_ref, wz = wz_ref, all else 0."""
    return tracking.desired_state(vx_ref, wz_ref, cfg.desired.height)
