"""Swing legs: Raibert footholds, swing trajectories, analytic Go2 leg IK/FK (ROS-free).

Leg geometry (trunk frame, REP-103; leg = FR, FL, RR, RL; sy = +1 left, -1 right): the hip
(abduction, axis x) joint sits at ``hip_i``; the thigh joint is ``l1 = 0.0955 m`` outward (sy) from
it; thigh (axis y) of length ``l2``; calf (axis y) of length ``l3`` to the foot-sphere centre.
With q = (q0, q1, q2):

    x_p = -l2 sin q1 - l3 sin(q1 + q2),   z_p = -l2 cos q1 - l3 cos(q1 + q2)
    p   = hip_i + Rx(q0) (x_p, sy l1, z_p)

Trajectories are planned relative to the base in the *heading* frame (world axes rotated by yaw,
origin at the base): start = the measured foot position at lift-off; end = the Raibert foothold

    xy = nominal_i + clip(gain v_hip T_stance / 2 + k (v - v_d), +-clip_x, +-clip_y)
    z  = -h + foot_radius - touchdown_depth

where nominal_i is the point under the thigh joint, v_hip = v + w_z x nominal_i is the hip's
horizontal velocity (heading frame) and h the estimated base height. The end point is re-planned
every tick with the current velocity. xy follows a quintic smoothstep from start to end; z adds
an ``apex_height`` bump 64 s^3 (1 - s)^3 to the straight start-end line (zero velocity at both
ends). A LATE leg (gait.py) holds the end xy and keeps reaching down at ``late_reach_speed`` up to
``late_reach_max`` below the planned end.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rtl_locomotion.locomotion_config import SwingConfig
from rtl_sim_bridge.go2_model import LEG_NAMES, Go2Config, leg_signs


# ----------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class LegGeometry:
    """Go2 leg figures needed by IK/FK, from the robot description."""

    hips: np.ndarray        # (4, 3) hip joint positions, trunk frame, m
    side: np.ndarray        # (4,) sy: +1 left, -1 right
    front: np.ndarray       # (4,) sx: +1 front, -1 rear
    l1: float               # thigh joint offset outward from the hip joint, m
    l2: float               # thigh length, m
    l3: float               # calf length (to the foot centre), m
    foot_radius: float      # m
    q_min: np.ndarray       # (12,) joint lower limits, rad (JOINT_NAMES order)
    q_max: np.ndarray       # (12,) joint upper limits, rad

    @classmethod
    def from_robot(cls, cfg: Go2Config) -> "LegGeometry":
        hx, hy, hz = cfg.hip.offset
        hips, side, front, q_min, q_max = [], [], [], [], []
        for leg in LEG_NAMES:
            sx, sy = leg_signs(leg)
            hips.append([sx * hx, sy * hy, hz])
            side.append(sy)
            front.append(sx)
            thigh = cfg.thigh.range_front if sx > 0 else cfg.thigh.range_rear
            for lo_hi in (cfg.hip.range, thigh, cfg.calf.range):
                q_min.append(lo_hi[0])
                q_max.append(lo_hi[1])
        return cls(np.array(hips, dtype=float), np.array(side, dtype=float), np.array(front, dtype=float),
                   float(cfg.thigh.offset), float(cfg.thigh.length), float(cfg.calf.length),
                   float(cfg.foot.radius), np.array(q_min), np.array(q_max))


def leg_fk(geom: LegGeometry, leg: int, q: np.ndarray) -> np.ndarray:
    """Foot-sphere centre (trunk frame, m) of leg index ``leg`` at joint angles q (3,)."""
    q0, q1, q2 = (float(v) for v in q)
    x = -geom.l2 * math.sin(q1) - geom.l3 * math.sin(q1 + q2)
    z = -geom.l2 * math.cos(q1) - geom.l3 * math.cos(q1 + q2)
    y = geom.side[leg] * geom.l1
    c0, s0 = math.cos(q0), math.sin(q0)
    return geom.hips[leg] + np.array([x, y * c0 - z * s0, y * s0 + z * c0])


def leg_jacobian(geom: LegGeometry, leg: int, q: np.ndarray) -> np.ndarray:
    """d(foot position, trunk frame)/dq (3, 3) of leg index ``leg``."""
    q0, q1, q2 = (float(v) for v in q)
    s1, c1 = math.sin(q1), math.cos(q1)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    x = -geom.l2 * s1 - geom.l3 * s12
    z = -geom.l2 * c1 - geom.l3 * c12
    y = geom.side[leg] * geom.l1
    c0, s0 = math.cos(q0), math.sin(q0)
    jac = np.empty((3, 3))
    jac[:, 0] = (0.0, -y * s0 - z * c0, y * c0 - z * s0)
    for col, (dx, dz) in ((1, (z, -x)), (2, (-geom.l3 * c12, geom.l3 * s12))):
        jac[:, col] = (dx, -dz * s0, dz * c0)
    return jac


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def leg_ik(geom: LegGeometry, leg: int, p: np.ndarray, min_length: float = 0.0,
           max_ratio: float = 1.0) -> tuple[np.ndarray, bool]:
    """Joint angles (3,) placing the foot centre of leg index ``leg`` at p (trunk frame, m).

    Knee-backward solution (q2 < 0, as the Go2 calf range requires). Returns (q, reachable);
    a p outside the usable shell (thigh-joint-to-foot distance in the leg plane outside
    [min_length, max_ratio (l2 + l3)], or inside the abduction offset) is projected onto it
    along the same direction and reported as not reachable.
    """
    d = np.asarray(p, dtype=float) - geom.hips[leg]
    sy_l1 = geom.side[leg] * geom.l1
    reachable = True
    r2 = d[1] * d[1] + d[2] * d[2] - geom.l1 * geom.l1
    if r2 <= 0.0:
        reachable = False
        r2 = 1e-12
    z = -math.sqrt(r2)
    q0 = _wrap(math.atan2(d[2], d[1]) - math.atan2(z, sy_l1))
    x = d[0]
    length = math.hypot(x, z)
    lo, hi = min_length, max_ratio * (geom.l2 + geom.l3)
    if length < lo or length > hi:
        reachable = False
        scale = min(max(length, lo), hi) / max(length, 1e-12)
        x, z, length = x * scale, z * scale, min(max(length, lo), hi)
    c2 = (length * length - geom.l2 ** 2 - geom.l3 ** 2) / (2.0 * geom.l2 * geom.l3)
    q2 = -math.acos(min(1.0, max(-1.0, c2)))
    q1 = math.atan2(-x, -z) - math.atan2(geom.l3 * math.sin(q2), geom.l2 + geom.l3 * math.cos(q2))
    return np.array([q0, _wrap(q1), q2]), reachable


# ----------------------------------------------------------------------------- trajectory
def smoothstep5(s: float) -> tuple[float, float]:
    """Quintic smoothstep and its derivative at s in [0, 1]."""
    s = min(1.0, max(0.0, s))
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2


def apex_bump(s: float) -> tuple[float, float]:
    """64 s^3 (1 - s)^3 (1 at s = 0.5, flat ends) and its derivative."""
    s = min(1.0, max(0.0, s))
    u = 1.0 - s
    return 64.0 * s ** 3 * u ** 3, 192.0 * s * s * u * u * (u - s)


def swing_point(p0: np.ndarray, p1: np.ndarray, s: float, duration: float,
                apex: float) -> tuple[np.ndarray, np.ndarray]:
    """Swing position and velocity at progress s in [0, 1] from p0 to p1 over ``duration`` s."""
    blend, dblend = smoothstep5(s)
    bump, dbump = apex_bump(s)
    delta = p1 - p0
    pos = p0 + delta * blend
    vel = delta * (dblend / duration)
    pos[2] += apex * bump
    vel[2] += apex * dbump / duration
    return pos, vel


def raibert_offset(v_hip_xy: np.ndarray, v_err_xy: np.ndarray, stance_duration: float,
                   cfg: SwingConfig) -> np.ndarray:
    """Foothold offset from the nominal point (heading frame xy, m), clipped to the box."""
    off = cfg.raibert_gain * v_hip_xy * (0.5 * stance_duration) + cfg.velocity_feedback * v_err_xy
    return np.clip(off, [-cfg.clip_x, -cfg.clip_y], [cfg.clip_x, cfg.clip_y])


# ----------------------------------------------------------------------------- planner
class SwingPlanner:
    """Per-leg swing trajectories and joint PD targets."""

    def __init__(self, cfg: SwingConfig, geom: LegGeometry, speed_limits: np.ndarray) -> None:
        self.cfg = cfg
        self.geom = geom
        self.speed_limits = np.asarray(speed_limits, dtype=float)
        outward = geom.side * (geom.l1 + cfg.foot_offset_y)
        self.nominal_body = geom.hips + np.stack([np.zeros(4), outward, np.zeros(4)], axis=1)
        self.start = np.zeros((4, 3))   # lift-off foot positions, heading frame rel. base
        self.end = np.zeros((4, 3))     # latest planned touchdown, heading frame rel. base

    def lift_off(self, leg: int, foot_heading: np.ndarray) -> None:
        """Start a swing of leg index ``leg`` from its measured foot position (heading frame)."""
        self.start[leg] = foot_heading

    def foothold(self, leg: int, r_hp: np.ndarray, v_h: np.ndarray, w_h: np.ndarray, v_des_h: np.ndarray,
                 height: float, stance_duration: float) -> np.ndarray:
        """Planned touchdown point (heading frame rel. base, m) of leg index ``leg``.

        ``r_hp`` is heading <- body rotation (roll, pitch only); v_h, w_h, v_des_h in the heading frame.
        """
        nominal = r_hp @ self.nominal_body[leg]
        v_hip = v_h[:2] + w_h[2] * np.array([-nominal[1], nominal[0]])
        off = raibert_offset(v_hip, v_h[:2] - v_des_h[:2], stance_duration, self.cfg)
        z = -height + self.geom.foot_radius - self.cfg.touchdown_depth
        return np.array([nominal[0] + off[0], nominal[1] + off[1], z])

    def target(self, leg: int, progress: float, swing_duration: float, end: np.ndarray,
               late_time: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Foot target position and velocity (heading frame rel. base) at swing progress."""
        self.end[leg] = end
        if late_time > 0.0:
            drop = min(self.cfg.late_reach_speed * late_time, self.cfg.late_reach_max)
            speed = self.cfg.late_reach_speed if drop < self.cfg.late_reach_max else 0.0
            return end - np.array([0.0, 0.0, drop]), np.array([0.0, 0.0, -speed])
        return swing_point(self.start[leg], end, progress, swing_duration, self.cfg.apex_height)

    def joint_targets(self, leg: int, p_h: np.ndarray, v_h: np.ndarray,
                      r_hp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint targets (q (3,), dq (3,)) for leg index ``leg``, clipped to ranges and speed limits."""
        p_body = r_hp.T @ p_h
        v_body = r_hp.T @ v_h
        q, _ = leg_ik(self.geom, leg, p_body, self.cfg.min_leg_length, self.cfg.max_leg_length_ratio)
        jac = leg_jacobian(self.geom, leg, q)
        lam = self.cfg.jacobian_damping
        dq = np.linalg.solve(jac.T @ jac + lam * np.eye(3), jac.T @ v_body)
        sl = slice(3 * leg, 3 * leg + 3)
        q = np.clip(q, self.geom.q_min[sl], self.geom.q_max[sl])
        dq = np.clip(dq, -self.speed_limits[sl], self.speed_limits[sl])
        return q, dq
