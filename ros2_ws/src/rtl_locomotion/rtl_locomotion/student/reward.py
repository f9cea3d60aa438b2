"""Reward of the HP-Student, exactly REFERENCE §4 (paper eq. 13-17, weights of the reference), ROS-free.

With ``e`` the tracking error before the step and ``e1`` after it (``e = s - s_d``, ``e_yaw = 0``),
``d_prev``/``d`` the distance to the *same* waypoint before/after, and the weights ``w.*`` of
``config/student.yaml`` (all magnitudes >= 0), the terms are:

==================  =================================================  ==============================
name                value                                              sign
==================  =================================================  ==============================
``lyapunov``        ``w.lyapunov * (e'Pe - e1'Pe1)``                   + when e'Pe decreases
``progress``        ``w.progress * (d_prev - d)``                      + when getting closer
``waypoint``        ``w.waypoint * exp(-w.waypoint_decay * T_reach)``  on reaching a waypoint
``goal``            ``w.goal``                                         on reaching the goal
``collision``       ``-w.collision``                                   on a body collision
``fall``            ``-w.fall``                                        on a fall
``energy``          ``-w.energy * p_motor``                            p = sum_j max(tau qd + L tau^2, 0)
``track_lin_vel``   ``w.track_lin_vel * exp(-|e1_v|^2 / sigma2)``      tracking bonus
``track_ang_vel``   ``w.track_ang_vel * exp(-|e1_w|^2 / sigma2)``      tracking bonus
``orientation``     ``-w.orientation * |e1_rpy|^2``
``height``          ``-w.height * |e1_h|``
==================  =================================================  ==============================

The per-step terms (tracking, orientation, height) use the error after the step, ``e1``. The motor power is
per joint ``max(tau_j qd_j + L tau_j^2, 0)`` summed over the joints (non-regenerative motors); given torques
and velocities of several physics sub-steps (rows), it is averaged over them.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from rtl_locomotion.student.config import STATE_DIM, RewardConfig

I_H = 0
RPY = slice(1, 4)


def motor_power_samples(tau: np.ndarray, qd: np.ndarray, copper_loss: float = 1.3) -> np.ndarray:
    """``sum_j max(tau_j qd_j + L tau_j^2, 0)`` (W) per row of ``tau``, ``qd`` (N m, rad/s)."""
    tau = np.asarray(tau, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if tau.shape != qd.shape:
        raise ValueError(f"tau and qd must have the same shape ({tau.shape} != {qd.shape})")
    return np.maximum(tau * qd + copper_loss * tau * tau, 0.0).sum(axis=-1)


def motor_power(tau: np.ndarray, qd: np.ndarray, copper_loss: float = 1.3) -> float:
    """Motor power (W); rows of 2-D inputs (sub-steps) are averaged."""
    return float(np.mean(motor_power_samples(tau, qd, copper_loss)))


@dataclass
class RewardInputs:
    """What one control step contributes to the reward."""

    e: np.ndarray                  # (10,) tracking error before the step
    e_next: np.ndarray             # (10,) after the step
    d_prev: float = 0.0            # distance to the step's waypoint before, m
    d: float = 0.0                 # distance to the same waypoint after, m
    waypoint_reached: bool = False
    steps_to_reach: int = 0        # T_reach of the paper's r_wp (only with waypoint_decay > 0)
    goal_reached: bool = False
    collision: bool = False
    fell: bool = False
    joint_torque: np.ndarray | None = None     # (12,) or (substeps, 12), N m
    joint_velocity: np.ndarray | None = None   # same shape, rad/s
    power: float | None = None                 # p_motor directly (W), instead of torque/velocity


@dataclass
class RewardTerms:
    """Each reward term separately (see the module table); :attr:`total` is their sum."""

    lyapunov: float = 0.0
    progress: float = 0.0
    waypoint: float = 0.0
    goal: float = 0.0
    collision: float = 0.0
    fall: float = 0.0
    energy: float = 0.0
    track_lin_vel: float = 0.0
    track_ang_vel: float = 0.0
    orientation: float = 0.0
    height: float = 0.0

    @property
    def total(self) -> float:
        return float(sum(getattr(self, f.name) for f in fields(self)))

    def as_dict(self) -> dict[str, float]:
        """The terms and ``total``, for logs."""
        d = asdict(self)
        d["total"] = self.total
        return d


TERM_NAMES = tuple(f.name for f in fields(RewardTerms))


class Reward:
    """The REFERENCE §4 reward with the weights of a :class:`RewardConfig`."""

    def __init__(self, cfg: RewardConfig) -> None:
        self.cfg = cfg
        self.P = np.asarray(cfg.P, dtype=float)
        if self.P.shape != (STATE_DIM, STATE_DIM) or not np.allclose(self.P, self.P.T):
            raise ValueError("P must be a symmetric 10x10 matrix")
        self._iv = np.asarray(cfg.lin_vel_index, dtype=int)
        self._iw = np.asarray(cfg.ang_vel_index, dtype=int)

    def lyapunov_value(self, e: np.ndarray) -> float:
        """``e'Pe``."""
        e = np.asarray(e, dtype=float)
        return float(e @ self.P @ e)

    def power(self, inp: RewardInputs) -> float:
        if inp.power is not None:
            return float(inp.power)
        if inp.joint_torque is None or inp.joint_velocity is None:
            return 0.0
        return motor_power(inp.joint_torque, inp.joint_velocity, self.cfg.copper_loss)

    def terms(self, inp: RewardInputs) -> RewardTerms:
        """All terms of one step."""
        w = self.cfg
        e = np.asarray(inp.e, dtype=float).reshape(-1)
        e1 = np.asarray(inp.e_next, dtype=float).reshape(-1)
        if e.shape != (STATE_DIM,) or e1.shape != (STATE_DIM,):
            raise ValueError(f"e and e_next must have {STATE_DIM} entries")
        ev, ew = e1[self._iv], e1[self._iw]
        return RewardTerms(
            lyapunov=w.lyapunov * (self.lyapunov_value(e) - self.lyapunov_value(e1)),
            progress=w.progress * (float(inp.d_prev) - float(inp.d)),
            waypoint=w.waypoint * math.exp(-w.waypoint_decay * inp.steps_to_reach) if inp.waypoint_reached else 0.0,
            goal=w.goal if inp.goal_reached else 0.0,
            collision=-w.collision if inp.collision else 0.0,
            fall=-w.fall if inp.fell else 0.0,
            energy=-w.energy * self.power(inp),
            track_lin_vel=w.track_lin_vel * math.exp(-float(ev @ ev) / w.track_sigma2),
            track_ang_vel=w.track_ang_vel * math.exp(-float(ew @ ew) / w.track_sigma2),
            orientation=-w.orientation * float(e1[RPY] @ e1[RPY]),
            height=-w.height * abs(float(e1[I_H])),
        )

    def __call__(self, inp: RewardInputs) -> tuple[float, RewardTerms]:
        """``(total, terms)``."""
        t = self.terms(inp)
        return t.total, t
