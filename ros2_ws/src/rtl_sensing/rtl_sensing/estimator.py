"""Base state estimator (ROS-free): a linear Kalman filter over IMU and leg kinematics.

REFERENCE.md §7. Filter state ``x = [vx, vy, vz, h]``: base linear velocity in the world
(``odom``) frame (m/s) and base height above the ground under the feet (m).

- **Predict** (every IMU sample): input ``a_world = R acc - g e_z`` (``acc`` = specific force in
  ``imu_link``, m/s^2; ``R`` = body -> world from the IMU quaternion), ``v += a_world dt``,
  ``h += vz dt + a_z dt^2 / 2``; ``P = F P F' + Q`` (``Q`` is added once per sample, as in the
  reference, whose values it keeps).
- **Correct** (every joint-state sample with at least ``min_stance_legs`` feet in contact): the
  measurement ``z = [v_leg (3), h_leg]`` is the mean over stance legs of

  * leg odometry. A stance foot does not move in the world: with ``p`` the foot in the trunk
    frame (forward kinematics), ``0 = d/dt (p_base + R p) = v_base + R (w x p + J(q) dq)``, so
    ``v_base = -R (w x p + J dq)`` (``w`` = gyro, body frame; ``J`` = analytic leg Jacobian);
  * foot height: ``h = -(R p)_z + foot_radius`` (the foot sphere centre is one radius above the
    contact point; the ground under the base is taken to be at the feet's level).

  ``H = I``; ``R_meas = r_scale diag(r_diag)``. Legs whose velocity is farther than
  ``leg_outlier_mps`` from the stance legs' median are dropped (slipping / just-landed feet).
- **Start** (``init_from_first_measurement``): the first measurement sets ``h``, and ``v`` too when
  it comes from at least ``init_velocity_legs`` stance legs; from fewer (the walking start lands on
  one foot, whose joint rates read about 0.7 m/s that the base does not have), ``v`` keeps the
  IMU's prediction and later measurements correct it.
- Orientation is the IMU quaternion; angular velocity is the gyro. Position: ``x, y``
  integrated from the filtered velocity (drifts; there is no absolute fix), ``z = h``. With no IMU
  sample for more than ``imu_timeout_s`` the estimate is ``attitude_stale`` (nothing replaces the
  attitude: a trot stands on two feet), and the legs stop on four feet.

Bad input: a non-finite or zero-norm IMU sample, or one that does not advance time, is skipped
and counted; a non-finite joint sample is skipped and counted; no stance feet -> predict only
(counted). Each sets :attr:`StateEstimator.last_reason` to a one-line explanation.

State vector (REFERENCE §1, used by the locomotion layer):
``s = [h, roll, pitch, yaw, vx, vy, vz, wx, wy, wz]`` with linear and angular velocities in the
heading frame (the world frame rotated by yaw only). Tracking error ``e = s - s_d`` with
``e_yaw = 0`` and ``s_d = [h_d, 0, 0, 0, vx_ref, 0, 0, 0, 0, wz_ref]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from rtl_common.config import load_yaml, spec
from rtl_common.geometry import quat_to_matrix, quat_to_rpy, rot_z
from rtl_common.tracking import (I_H, I_PITCH, I_ROLL, I_VX, I_VY, I_VZ, I_WX, I_WY, I_WZ, I_YAW,  # noqa: F401
                                 STATE_DIM, desired_state, state_vector, tracking_error)

CONFIG = Path(__file__).with_name("config") / "estimator.yaml"
LEG_NAMES: tuple[str, ...] = ("FR", "FL", "RR", "RL")  # same order as rtl_sim_bridge.go2_model


# ----------------------------------------------------------------------------- configuration
@dataclass
class EstimatorConfig:
    """Kalman filter parameters (``config/estimator.yaml``). Units: m, s, rad."""

    process_noise: list[float] = spec([1.42e-5, 1.58e-5, 8.75e-5, 2e-5], gt=0.0, le=10.0, length=4,
                                      doc="Q diagonal per IMU sample: vx, vy, vz (m/s)^2, h m^2")
    measurement_noise_scale: float = spec(0.03, gt=0.0, le=100.0, doc="R = scale * diag(measurement_noise)")
    measurement_noise: list[float] = spec([0.337, 0.149, 0.684, 0.68], gt=0.0, le=100.0, length=4,
                                          doc="R diagonal (before scaling): vx, vy, vz, h")
    gravity: float = spec(9.81, gt=0.0, le=20.0, doc="m/s^2")
    initial_velocity_std: float = spec(0.1, gt=0.0, le=10.0, doc="m/s, P0")
    initial_height_std: float = spec(0.05, gt=0.0, le=10.0, doc="m, P0")
    initial_height: float = spec(0.30, ge=0.0, le=2.0, doc="m, used until the first leg measurement")
    init_from_first_measurement: bool = spec(True, doc="the first leg measurement sets h (and v) directly")
    init_velocity_legs: int = spec(3, ge=1, le=4,
                                   doc="stance legs the first measurement needs to set v as well (fewer: v keeps "
                                       "the IMU's prediction); one just-landed foot reads the landing's joint "
                                       "rates, not the base's velocity")
    max_dt: float = spec(0.05, gt=0.0, le=1.0, doc="s; a longer IMU gap is integrated as this (and counted)")
    min_stance_legs: int = spec(1, ge=1, le=4, doc="feet in contact needed for a correction")
    leg_outlier_mps: float = spec(0.5, gt=0.0, le=10.0,
                                  doc="drop a stance leg whose velocity is this far from the median, m/s")
    desired_height: float = spec(0.30, gt=0.0, le=1.0, doc="h in s_d, m")
    imu_timeout_s: float = spec(0.25, ge=0.0, le=10.0,
                                doc="s without an IMU sample (after the first) before the attitude is stale: "
                                    "the estimate says so and the legs stop on four feet; 0: never")


def load_estimator_config(path: str | Path | None = None, overrides: dict | None = None) -> EstimatorConfig:
    """Load ``config/estimator.yaml`` (or ``path``) with optional overrides."""
    return load_yaml(EstimatorConfig, path or CONFIG, overrides)


# ----------------------------------------------------------------------------- leg kinematics
class LegKinematics:
    """Forward kinematics and Jacobians of the four legs (trunk frame), vectorised.

    Same chain as ``rtl_sim_bridge.go2_model.foot_position``: hip joint at
    ``(sx hx, sy hy, hz)``, abduction about x, thigh joint ``sy d`` outward, thigh and calf
    pitch about y, calf length to the foot-sphere centre. With ``s1 = sin q1``,
    ``s12 = sin(q1 + q2)`` etc. the foot before abduction is
    ``u = (-L1 s1 - L2 s12, sy d, -L1 c1 - L2 c12)`` and ``p = hip + Rx(q0) u``.
    """

    def __init__(self, hip_offset: Sequence[float], thigh_offset: float, thigh_length: float,
                 calf_length: float, foot_radius: float) -> None:
        hx, hy, hz = (float(v) for v in hip_offset)
        self.sx = np.array([1.0 if leg[0] == "F" else -1.0 for leg in LEG_NAMES])
        self.sy = np.array([1.0 if leg[1] == "L" else -1.0 for leg in LEG_NAMES])
        self.hip = np.stack([self.sx * hx, self.sy * hy, np.full(4, hz)], axis=1)   # (4, 3)
        self.d, self.l1, self.l2 = float(thigh_offset), float(thigh_length), float(calf_length)
        self.foot_radius = float(foot_radius)

    @classmethod
    def from_robot(cls, robot: Any) -> "LegKinematics":
        """From a ``rtl_sim_bridge.go2_model.Go2Config`` (duck-typed)."""
        return cls(robot.hip.offset, robot.thigh.offset, robot.thigh.length, robot.calf.length, robot.foot.radius)

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Feet (4, 3) in the trunk frame (m) and Jacobians (4, 3, 3) d p / d (q0, q1, q2)."""
        q = np.asarray(q, dtype=float).reshape(4, 3)
        q0, q1, q12 = q[:, 0], q[:, 1], q[:, 1] + q[:, 2]
        c0, s0 = np.cos(q0), np.sin(q0)
        c1, s1, c12, s12 = np.cos(q1), np.sin(q1), np.cos(q12), np.sin(q12)
        ux = -self.l1 * s1 - self.l2 * s12
        uy = self.sy * self.d
        uz = -self.l1 * c1 - self.l2 * c12
        feet = self.hip + np.stack([ux, c0 * uy - s0 * uz, s0 * uy + c0 * uz], axis=1)
        jac = np.zeros((4, 3, 3))
        jac[:, 1, 0] = -s0 * uy - c0 * uz
        jac[:, 2, 0] = c0 * uy - s0 * uz
        # d u / d q1 = (uz, 0, -ux); d u / d q2 = (-L2 c12, 0, L2 s12); then rotate by Rx(q0).
        for k, (ax, az) in ((1, (uz, -ux)), (2, (-self.l2 * c12, self.l2 * s12))):
            jac[:, 0, k] = ax
            jac[:, 1, k] = -s0 * az
            jac[:, 2, k] = c0 * az
        return feet, jac


# ----------------------------------------------------------------------------- the filter
@dataclass
class StateEstimate:
    """One estimate. Frames: world = ``odom``; body = ``base_link``."""

    stamp: float                 # s (sim time of the last sample used)
    position: np.ndarray         # (3,) world, m: x, y integrated, z = height
    quat_wxyz: np.ndarray        # (4,) body -> world (from the IMU)
    rpy: np.ndarray              # (3,) rad, ZYX
    v_world: np.ndarray          # (3,) m/s
    w_body: np.ndarray           # (3,) rad/s (gyro)
    height: float                # m above the ground under the feet
    covariance: np.ndarray       # (4, 4) of [vx, vy, vz, h]
    n_stance: int                # stance legs used in the last correction
    initialised: bool            # a leg measurement has been fused
    attitude_stale: bool = False  # no IMU sample for more than imu_timeout_s: orientation and rates frozen

    @property
    def s(self) -> np.ndarray:
        """The 10-dim state (velocities in the heading frame)."""
        return state_vector(self.height, self.quat_wxyz, self.v_world, self.w_body)

    def error(self, vx_ref: float, wz_ref: float, height_ref: float = 0.30) -> tuple[np.ndarray, np.ndarray]:
        """(e, s_d) against the navigation reference (vx_ref m/s, wz_ref rad/s)."""
        s_d = desired_state(vx_ref, wz_ref, height_ref)
        return tracking_error(self.s, s_d), s_d


@dataclass
class EstimatorCounters:
    imu_samples: int = 0
    imu_rejected: int = 0            # non-finite / zero quaternion
    imu_out_of_order: int = 0        # stamp did not advance
    imu_gaps: int = 0                # dt > max_dt (clipped)
    leg_samples: int = 0
    leg_rejected: int = 0            # non-finite joints / contacts
    no_stance: int = 0               # fewer stance legs than min_stance_legs: predict only
    legs_dropped: int = 0            # stance legs rejected as outliers
    reasons: dict[str, int] = field(default_factory=dict)


class StateEstimator:
    """Kalman filter of REFERENCE §7. Call :meth:`predict` per IMU sample and :meth:`correct` per
    joint-state sample (any interleaving; both take sim-time stamps, s); :meth:`update_measurement`
    is the correction with a ready (v_world, h) measurement. :meth:`estimate` gives the output."""

    def __init__(self, cfg: EstimatorConfig | None = None, robot: Any = None,
                 kinematics: LegKinematics | None = None) -> None:
        self.cfg = cfg if cfg is not None else load_estimator_config()
        if kinematics is None:
            if robot is None:
                from rtl_sim_bridge.go2_model import load_robot_config  # the robot description
                robot = load_robot_config()
            kinematics = LegKinematics.from_robot(robot)
        self.kin = kinematics
        c = self.cfg
        self.Q = np.diag(np.asarray(c.process_noise, dtype=float))
        self.R = c.measurement_noise_scale * np.diag(np.asarray(c.measurement_noise, dtype=float))
        self.reset()

    def reset(self, position: Sequence[float] = (0.0, 0.0), stamp: float | None = None) -> None:
        """Back to rest at ``position`` (x, y in m); orientation identity until the next IMU sample."""
        c = self.cfg
        self.x = np.array([0.0, 0.0, 0.0, c.initial_height])
        self.P = np.diag([c.initial_velocity_std ** 2] * 3 + [c.initial_height_std ** 2])
        self.xy = np.array(position, dtype=float)[:2].copy()
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.rot = np.eye(3)
        self.gyro = np.zeros(3)
        self.stamp_imu: float | None = stamp
        self.stamp: float = 0.0 if stamp is None else float(stamp)
        self.n_stance = 0
        self.initialised = False
        self.counters = EstimatorCounters()
        self.last_reason = ""

    def _note(self, reason: str) -> None:
        self.last_reason = reason
        key = reason.split(":")[0]
        self.counters.reasons[key] = self.counters.reasons.get(key, 0) + 1

    # -- IMU: orientation, angular velocity, prediction -----------------------------------
    def predict(self, stamp: float, quat_wxyz: Sequence[float], gyro: Sequence[float],
                acc: Sequence[float]) -> bool:
        """Fuse one IMU sample (stamp s; quaternion w x y z; gyro rad/s; specific force m/s^2,
        both in ``imu_link`` = body axes). Returns False (and counts why) when it is skipped."""
        self.counters.imu_samples += 1
        quat = np.asarray(quat_wxyz, dtype=float)
        gyro_a = np.asarray(gyro, dtype=float)
        acc_a = np.asarray(acc, dtype=float)
        if quat.shape != (4,) or gyro_a.shape != (3,) or acc_a.shape != (3,):
            self.counters.imu_rejected += 1
            self._note("imu rejected: wrong shape")
            return False
        if not (math.isfinite(stamp) and np.isfinite(quat).all() and np.isfinite(gyro_a).all()
                and np.isfinite(acc_a).all()):
            self.counters.imu_rejected += 1
            self._note("imu rejected: non-finite value")
            return False
        norm = float(np.linalg.norm(quat))
        if norm < 1e-6:
            self.counters.imu_rejected += 1
            self._note("imu rejected: zero quaternion")
            return False
        if self.stamp_imu is not None and stamp <= self.stamp_imu:
            self.counters.imu_out_of_order += 1
            self._note(f"imu skipped: stamp {stamp:.4f} does not advance past {self.stamp_imu:.4f}")
            return False
        self.quat = quat / norm
        self.rot = quat_to_matrix(self.quat)
        self.gyro = gyro_a.copy()
        if self.stamp_imu is None:          # first sample: orientation only, nothing to integrate
            self.stamp_imu = self.stamp = float(stamp)
            return True
        dt = float(stamp) - self.stamp_imu
        if dt > self.cfg.max_dt:
            self.counters.imu_gaps += 1
            self._note(f"imu gap: {dt:.3f} s > max_dt, integrated as {self.cfg.max_dt} s")
            dt = self.cfg.max_dt
        self.stamp_imu = self.stamp = float(stamp)
        a = self.rot @ acc_a
        a[2] -= self.cfg.gravity
        x = self.x
        x[3] += x[2] * dt + 0.5 * a[2] * dt * dt
        x[0:3] += a * dt
        # P = F P F' with F = I + dt e_h e_vz'  (h row picks up vz).
        P = self.P
        P[3, :] += dt * P[2, :]
        P[:, 3] += dt * P[:, 2]
        P += self.Q
        self.xy += x[0:2] * dt
        return True

    # -- legs: measurement ----------------------------------------------------------------
    def leg_measurement(self, q: Sequence[float], dq: Sequence[float],
                        contacts: Sequence[bool]) -> tuple[np.ndarray, float, int] | None:
        """(v_world (3), h (m), legs used) from stance legs, or None with no usable leg."""
        feet, jac = self.kin.forward(np.asarray(q, dtype=float))
        stance = np.asarray(contacts, dtype=bool).reshape(4)
        if int(stance.sum()) < self.cfg.min_stance_legs:
            return None
        dq3 = np.asarray(dq, dtype=float).reshape(4, 3)
        wx, wy, wz = self.gyro
        fx, fy, fz = feet[:, 0], feet[:, 1], feet[:, 2]
        w_cross_p = np.stack([wy * fz - wz * fy, wz * fx - wx * fz, wx * fy - wy * fx], axis=1)
        v_rel = (jac @ dq3[:, :, None])[:, :, 0] + w_cross_p        # foot velocity rel. to the base, body
        v_legs = -(v_rel @ self.rot.T)                              # base velocity, world, per leg
        h_legs = self.kin.foot_radius - feet @ self.rot[2]          # -(R p)_z + r
        idx = np.flatnonzero(stance)
        if idx.size >= 3:
            srt = np.sort(v_legs[idx], axis=0)
            mid = idx.size // 2
            med = srt[mid] if idx.size % 2 else 0.5 * (srt[mid - 1] + srt[mid])
            dev = v_legs[idx] - med
            good = np.sqrt((dev * dev).sum(axis=1)) <= self.cfg.leg_outlier_mps
            self.counters.legs_dropped += int(idx.size - good.sum())
            idx = idx[good]
            if idx.size < self.cfg.min_stance_legs:
                return None
        return v_legs[idx].mean(axis=0), float(h_legs[idx].mean()), int(idx.size)

    def correct(self, stamp: float, q: Sequence[float], dq: Sequence[float],
                contacts: Sequence[bool]) -> bool:
        """Fuse one joint-state sample (12 angles rad, 12 rates rad/s, JOINT_NAMES order) and the
        four contact flags (FR, FL, RR, RL). Returns False (and counts why) when not fused."""
        self.counters.leg_samples += 1
        q_a, dq_a = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
        if q_a.size != 12 or dq_a.size != 12 or len(contacts) != 4:
            self.counters.leg_rejected += 1
            self._note("joints rejected: wrong size")
            return False
        if not (np.isfinite(q_a).all() and np.isfinite(dq_a).all() and math.isfinite(stamp)):
            self.counters.leg_rejected += 1
            self._note("joints rejected: non-finite value")
            return False
        meas = self.leg_measurement(q_a, dq_a, contacts)
        if meas is None:
            self.counters.no_stance += 1
            self.n_stance = 0
            self._note("no stance legs: predict only")
            return False
        v, h, n = meas
        return self.update_measurement(stamp, v, h, n)

    def update_measurement(self, stamp: float, v_world: Sequence[float], height: float, n_stance: int = 4) -> bool:
        """The Kalman correction with a ready measurement: base velocity (world, m/s) and height (m)."""
        z = np.array([v_world[0], v_world[1], v_world[2], height], dtype=float)
        if not (np.isfinite(z).all() and math.isfinite(stamp)):
            self.counters.leg_rejected += 1
            self._note("measurement rejected: non-finite value")
            return False
        self.n_stance = int(n_stance)
        self.stamp = max(self.stamp, float(stamp))
        if not self.initialised and self.cfg.init_from_first_measurement:
            if n_stance >= self.cfg.init_velocity_legs:
                self.x = z
                self.P = self.R.copy()
            else:                                     # the height only; v stays the IMU's, with its covariance
                self.x[3] = z[3]
                self.P[3, :] = self.P[:, 3] = 0.0
                self.P[3, 3] = self.R[3, 3]
                self._note(f"initialised from {n_stance} stance legs: the height only")
            self.initialised = True
            return True
        self.initialised = True
        S = self.P + self.R
        K = np.linalg.solve(S, self.P).T         # P S^-1 (P, S symmetric)
        self.x = self.x + K @ (z - self.x)
        IK = np.eye(4) - K
        self.P = IK @ self.P @ IK.T + K @ self.R @ K.T   # Joseph form: stays symmetric PSD
        return True

    # -- output ---------------------------------------------------------------------------
    def imu_age(self, stamp: float) -> float:
        """Sim seconds from the newest IMU sample to ``stamp`` (inf before the first one)."""
        return math.inf if self.stamp_imu is None else float(stamp) - self.stamp_imu

    def attitude_stale(self, stamp: float | None = None) -> bool:
        """True when the newest IMU sample is more than ``imu_timeout_s`` older than ``stamp`` (default:
        the newest sample of any kind), after a first one: the orientation and rates are frozen."""
        limit = self.cfg.imu_timeout_s
        stamp = self.stamp if stamp is None else stamp
        return limit > 0.0 and self.stamp_imu is not None and self.imu_age(stamp) > limit + 1e-9

    def estimate(self) -> StateEstimate:
        h = float(self.x[3])
        return StateEstimate(
            stamp=self.stamp,
            position=np.array([self.xy[0], self.xy[1], h]),
            quat_wxyz=self.quat.copy(),
            rpy=quat_to_rpy(self.quat),
            v_world=self.x[0:3].copy(),
            w_body=self.gyro.copy(),
            height=h,
            covariance=self.P.copy(),
            n_stance=self.n_stance,
            initialised=self.initialised,
            attitude_stale=self.attitude_stale(),
        )
