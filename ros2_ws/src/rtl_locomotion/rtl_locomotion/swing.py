"""Swing legs: Raibert footholds, swing trajectories, analytic Go2 leg IK/FK (ROS-free).

Leg geometry (trunk frame, REP-103; leg = FR, FL, RR, RL; sy = +1 left, -1 right): the hip
(abduction, axis x) joint sits at ``hip_i``; the thigh joint is ``l1 = 0.0955 m`` outward (sy) from
it; thigh (axis y) of length ``l2``; calf (axis y) of length ``l3`` to the foot-sphere centre.
With q = (q0, q1, q2):

    x_p = -l2 sin q1 - l3 sin(q1 + q2),   z_p = -l2 cos q1 - l3 cos(q1 + q2)
    p   = hip_i + Rx(q0) (x_p, sy l1, z_p)

Trajectories are planned in the world frame from the estimated base pose (so the foot leaves
and reaches the ground with zero velocity over ground): start = the measured foot position at
lift-off; end = the Raibert foothold, re-planned every tick,

    xy = hip_i(t_touchdown) + clip(gain v_hip T_stance / 2 + k (v - v_d), +-clip_x, +-clip_y)
    z  = ground(xy) - touchdown_depth

where hip_i is the point under the thigh joint (predicted to touchdown with the current velocity
and yaw rate), v_hip = v + w_z x hip_i its horizontal velocity, the offset is clipped in the
heading frame, and ground(xy) the foot-centre height of a plane through the feet's latest
contact points (GroundPlane; before three feet have touched: base z - h + foot radius, h the
estimated base height). xy follows a quintic smoothstep from start to
end; z adds an ``apex_height`` bump 64 s^3 (1 - s)^3 to the straight start-end line (zero
velocity at both ends), while xy already arrives at progress ``xy_fraction`` so the foot comes
down vertically over ground. A LATE leg (gait.py; no touchdown yet) holds the planned end xy and
keeps reaching down at ``late_reach_speed`` up to ``late_reach_max`` below it; a LOST leg (loaded,
contact lost) does the same from its last contact point. The world targets are turned
into base-relative ones (p - p_base, v - v_base - w x r) and then into joint targets by IK.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rtl_locomotion.locomotion_config import SwingConfig
from rtl_locomotion.state import rot_z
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


def swing_point(p0: np.ndarray, p1: np.ndarray, s: float, duration: float, apex: float,
                xy_fraction: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Swing position and velocity at progress s in [0, 1] from p0 to p1 over ``duration`` s.

    xy completes its smoothstep at progress ``xy_fraction`` (then holds), so the foot comes down
    vertically over ground; z is the straight start-end line plus the apex bump over the whole swing.
    """
    blend, dblend = smoothstep5(s / xy_fraction)
    bump, dbump = apex_bump(s)
    line, dline = smoothstep5(s)
    delta = p1 - p0
    pos = p0 + delta * blend
    vel = delta * (dblend / (duration * xy_fraction))
    pos[2] = p0[2] + delta[2] * line + apex * bump
    vel[2] = (delta[2] * dline + apex * dbump) / duration
    return pos, vel


def raibert_offset(v_hip_xy: np.ndarray, v_err_xy: np.ndarray, stance_duration: float,
                   cfg: SwingConfig) -> np.ndarray:
    """Foothold offset from the nominal point (heading frame xy, m), clipped to the box."""
    off = cfg.raibert_gain * v_hip_xy * (0.5 * stance_duration) + cfg.velocity_feedback * v_err_xy
    return np.clip(off, [-cfg.clip_x, -cfg.clip_y], [cfg.clip_x, cfg.clip_y])


# ----------------------------------------------------------------------------- planner
class GroundPlane:
    """Local ground estimate for footholds: the foot-centre height at a point (world z, m).

    With ``use_feet`` it fits a plane z = c0 + c1 x + c2 y through the latest contact positions
    of the four feet (a foot's point is updated every tick it is loaded and in contact); before
    three feet have touched, or without ``use_feet``, it is the ground under the base
    (base z - h) plus the foot radius.
    """

    def __init__(self, foot_radius: float, use_feet: bool) -> None:
        self.foot_radius = foot_radius
        self.use_feet = use_feet
        self.points = np.zeros((4, 3))
        self.known = np.zeros(4, dtype=bool)
        self.coef = np.zeros(3)
        self.fitted = False
        self._base_z = 0.0

    def update(self, feet_world: np.ndarray, touching: np.ndarray, base_ground_z: float) -> None:
        """Store contact points of feet that are loaded and in contact; refit the plane."""
        touching = np.asarray(touching, dtype=bool)
        self.points[touching] = feet_world[touching]
        self.known |= touching
        self._base_z = base_ground_z + self.foot_radius
        if self.use_feet and touching.any() and self.known.sum() >= 3:
            pts = self.points[self.known]
            mat = np.column_stack((np.ones(len(pts)), pts[:, 0], pts[:, 1]))
            normal = mat.T @ mat
            if abs(np.linalg.det(normal)) > 1e-12:   # feet not collinear
                self.coef = np.linalg.solve(normal, mat.T @ pts[:, 2])
                self.fitted = True

    def foot_z(self, x: float, y: float) -> float:
        """Estimated foot-centre z (world, m) of a foot standing at (x, y)."""
        if self.fitted:
            return float(self.coef[0] + self.coef[1] * x + self.coef[2] * y)
        return self._base_z


class SwingPlanner:
    """Per-leg swing trajectories (world frame, from the estimated base pose) and joint PD targets."""

    def __init__(self, cfg: SwingConfig, geom: LegGeometry, speed_limits: np.ndarray) -> None:
        self.cfg = cfg
        self.geom = geom
        self.speed_limits = np.asarray(speed_limits, dtype=float)
        outward = geom.side * (geom.l1 + cfg.foot_offset_y)
        self.nominal_body = geom.hips + np.stack([np.zeros(4), outward, np.zeros(4)], axis=1)
        self.start = np.zeros((4, 3))   # lift-off foot positions, world, m
        self.end = np.zeros((4, 3))     # latest planned touchdown points, world, m

    def lift_off(self, leg: int, foot_world: np.ndarray) -> None:
        """Start a swing of leg index ``leg`` from its measured foot position (world, m)."""
        self.start[leg] = foot_world

    def foothold(self, leg: int, base_pos: np.ndarray, r_body: np.ndarray, yaw: float, v_world: np.ndarray,
                 wz: float, vx_ref: float, ground: "GroundPlane", time_left: float,
                 stance_duration: float) -> np.ndarray:
        """Planned touchdown point (world, m) of leg index ``leg``, stored as its swing end.

        The hip's horizontal position is predicted ``time_left`` s ahead at the current velocity
        and yaw rate; the Raibert offset (heading frame, clipped) is added; z is the estimated
        foot-centre height at touchdown (``ground``) minus ``touchdown_depth``.
        """
        cfg = self.cfg
        r_head = rot_z(yaw)
        nominal = r_body @ self.nominal_body[leg]
        nominal[2] = 0.0
        hip_now = nominal
        hip_then = rot_z(wz * time_left) @ hip_now
        v_hip = v_world + wz * np.array([-hip_now[1], hip_now[0], 0.0])
        v_hip_h = r_head.T @ v_hip
        v_err_h = r_head.T @ v_world - np.array([vx_ref, 0.0, 0.0])
        off_h = raibert_offset(v_hip_h[:2], v_err_h[:2], stance_duration, cfg)
        off = r_head @ np.array([off_h[0], off_h[1], 0.0])
        end = base_pos + v_world * time_left + hip_then + off
        end[2] = ground.foot_z(end[0], end[1]) - cfg.touchdown_depth
        self.end[leg] = end
        return end

    def target(self, leg: int, progress: float, swing_duration: float, late: bool = False,
               late_time: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Foot target position and velocity (world) at swing progress, towards the stored end.

        A LATE leg (contact due or lost ``late_time`` s ago) holds the end xy (the planned foothold,
        or the last contact point) and reaches down at ``late_reach_speed``, at most
        ``late_reach_max`` below it.
        """
        end = self.end[leg]
        if late:
            drop = min(self.cfg.late_reach_speed * late_time, self.cfg.late_reach_max)
            speed = self.cfg.late_reach_speed if drop < self.cfg.late_reach_max else 0.0
            return end - np.array([0.0, 0.0, drop]), np.array([0.0, 0.0, -speed])
        return swing_point(self.start[leg], end, progress, swing_duration, self.cfg.apex_height,
                           self.cfg.xy_fraction)

    def joint_targets(self, leg: int, p_world: np.ndarray, v_world: np.ndarray, base_pos: np.ndarray,
                      base_vel: np.ndarray, w_world: np.ndarray,
                      r_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint targets (q (3,), dq (3,)) putting the foot at p_world moving at v_world.

        Relative to the base: p_rel = p - base_pos, v_rel = v - base_vel - w x p_rel, rotated into
        the trunk frame; q from IK, dq from the (damped) leg Jacobian; clipped to the joint ranges
        and speed limits.
        """
        p_rel = p_world - base_pos
        w = w_world
        v_rel = v_world - base_vel - np.array([w[1] * p_rel[2] - w[2] * p_rel[1], w[2] * p_rel[0] - w[0] * p_rel[2],
                                               w[0] * p_rel[1] - w[1] * p_rel[0]])
        p_body = r_body.T @ p_rel
        v_body = r_body.T @ v_rel
        q, _ = leg_ik(self.geom, leg, p_body, self.cfg.min_leg_length, self.cfg.max_leg_length_ratio)
        jac = leg_jacobian(self.geom, leg, q)
        lam = self.cfg.jacobian_damping
        dq = np.linalg.solve(jac.T @ jac + lam * np.eye(3), jac.T @ v_body)
        sl = slice(3 * leg, 3 * leg + 3)
        q = np.clip(q, self.geom.q_min[sl], self.geom.q_max[sl])
        dq = np.clip(dq, -self.speed_limits[sl], self.speed_limits[sl])
        return q, dq
