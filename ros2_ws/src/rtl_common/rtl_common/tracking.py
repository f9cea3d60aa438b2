"""The 10-dim locomotion state, the desired state and the tracking error (REFERENCE §1), ROS-free.

``s = [h, roll, pitch, yaw, vx, vy, vz, wx, wy, wz]``: h the base height above the ground under
the robot (m), ZYX Euler angles (rad), linear (m/s) and angular (rad/s) velocities in the heading
frame (world rotated by yaw). ``e = s - s_d`` with ``e_yaw = 0`` (heading is steered through wz).
One definition for the estimator, the controller, the teacher and the student.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from rtl_common.geometry import quat_to_matrix, quat_to_rpy, rot_z

STATE_DIM = 10
STATE_NAMES = ("h", "roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz")
I_H, I_ROLL, I_PITCH, I_YAW, I_VX, I_VY, I_VZ, I_WX, I_WY, I_WZ = range(STATE_DIM)


def state_vector(height: float, quat_wxyz: Sequence[float], v_world: Sequence[float],
                 w_body: Sequence[float]) -> np.ndarray:
    """s from the height (m), orientation (w, x, y, z), world velocity (m/s), body rates (rad/s)."""
    rpy = quat_to_rpy(quat_wxyz)
    r_hw = rot_z(float(rpy[2])).T  # world -> heading
    v_h = r_hw @ np.asarray(v_world, dtype=float)
    w_h = r_hw @ (quat_to_matrix(quat_wxyz) @ np.asarray(w_body, dtype=float))
    return np.concatenate(([float(height)], rpy, v_h, w_h))


def desired_state(vx_ref: float, wz_ref: float, height: float = 0.30) -> np.ndarray:
    """s_d = [height, 0, 0, 0, vx_ref, 0, 0, 0, 0, wz_ref]."""
    sd = np.zeros(STATE_DIM)
    sd[I_H], sd[I_VX], sd[I_WZ] = height, vx_ref, wz_ref
    return sd


def tracking_error(s: np.ndarray, s_d: np.ndarray) -> np.ndarray:
    """e = s - s_d, with e_yaw = 0."""
    e = np.asarray(s, dtype=float) - np.asarray(s_d, dtype=float)
    e[I_YAW] = 0.0
    return e


class RateLimiter:
    """``value`` follows a target with ``|d value / dt| <= rate`` (units per second)."""

    def __init__(self, rate: float, value: float = 0.0) -> None:
        self.rate = float(rate)
        self.value = float(value)

    def step(self, target: float, dt: float) -> float:
        dv = self.rate * max(float(dt), 0.0)
        self.value += min(max(float(target) - self.value, -dv), dv)
        return self.value

    def reset(self, value: float = 0.0) -> None:
        self.value = float(value)


def ramped(value: float, t: float, ramp_s: float) -> float:
    """``value`` scaled linearly from 0 at sim time 0 to 1 at ``ramp_s`` s (``ramp_s <= 0``: no ramp).

    The fixed reference used without navigation starts from standstill this way, so that the
    start itself (e_vx = -vx_ref, the edge of the safety set at 0.4 m/s) does not trigger the teacher.
    """
    if ramp_s <= 0.0:
        return float(value)
    return float(value) * min(max(float(t) / ramp_s, 0.0), 1.0)


class DefaultReference:
    """The (vx m/s, wz rad/s) reference used while navigation sends none: vx ramped in over ``ramp_s``
    s of sim time (:func:`ramped`). One definition for the sensing and leg-controller nodes and the
    fast loop, so the error and the controller always see the same reference."""

    def __init__(self, vx: float, wz: float, ramp_s: float) -> None:
        self.vx, self.wz, self.ramp_s = float(vx), float(wz), float(ramp_s)

    def at(self, t: float) -> tuple[float, float]:
        return ramped(self.vx, t, self.ramp_s), self.wz
