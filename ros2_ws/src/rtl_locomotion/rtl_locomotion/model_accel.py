"""Model acceleration (REFERENCE §5) and the action set A (REFERENCE §1), ROS-free.

From the tracking error ``e = s - s_d`` (state.py):

    a_lin = Kp_p (p_d - p) + Kd_p (v_d - v)  = -Kp_p * (0, 0, e_h)            - Kd_p * (e_vx, e_vy, e_vz)
    a_ang = Kp_o (rpy_d - rpy) + Kd_o (w_d - w) = -Kp_o * (e_roll, e_pitch, 0) - Kd_o * (e_wx, e_wy, e_wz)

(only the height of p matters; rpy_d = 0 with yaw not regulated; w_d = (0, 0, wz_ref)), then
clipped elementwise to A. The result is the action ``a = [a_v (3), a_w (3)]``, read by the stance
force distribution in the body frame (the reference design; it equals the heading frame up to
roll and pitch).
"""
from __future__ import annotations

import numpy as np

from rtl_locomotion.locomotion_config import ActionSetConfig, ModelAccelConfig
from rtl_locomotion.state import I_H, I_PITCH, I_ROLL, I_VX, I_VZ, I_WX, I_WZ, STATE_DIM

ACTION_DIM = 6


def action_bounds(aset: ActionSetConfig) -> np.ndarray:
    """Elementwise bound of A (6,): (max_lin x3, max_ang x3)."""
    return np.array([aset.max_lin] * 3 + [aset.max_ang] * 3)


def is_valid_action(a: object) -> bool:
    """True if ``a`` is a finite numeric array of shape (6,)."""
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return False
    return arr.shape == (ACTION_DIM,) and bool(np.all(np.isfinite(arr)))


def in_action_set(a: object, aset: ActionSetConfig) -> bool:
    """True if ``a`` is valid (finite, shape 6) and inside A."""
    if not is_valid_action(a):
        return False
    return bool(np.all(np.abs(np.asarray(a, dtype=float)) <= action_bounds(aset)))


def clip_to_action_set(a: np.ndarray, aset: ActionSetConfig) -> np.ndarray:
    """Elementwise clip into A."""
    lim = action_bounds(aset)
    return np.clip(np.asarray(a, dtype=float), -lim, lim)


def model_accel(e: np.ndarray, gains: ModelAccelConfig, aset: ActionSetConfig) -> np.ndarray:
    """PD model acceleration from the tracking error e (10,), clipped to A; returns a (6,)."""
    e = np.asarray(e, dtype=float)
    if e.shape != (STATE_DIM,):
        raise ValueError(f"tracking error must have shape ({STATE_DIM},), got {e.shape}")
    e_pos = np.array([0.0, 0.0, e[I_H]])
    e_rpy = np.array([e[I_ROLL], e[I_PITCH], 0.0])
    a_lin = -np.asarray(gains.kp_pos) * e_pos - np.asarray(gains.kd_vel) * e[I_VX:I_VZ + 1]
    a_ang = -np.asarray(gains.kp_rpy) * e_rpy - np.asarray(gains.kd_omega) * e[I_WX:I_WZ + 1]
    return clip_to_action_set(np.concatenate((a_lin, a_ang)), aset)
