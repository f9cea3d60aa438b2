"""The leg controller's own state for ticks without the estimator's (ROS-free).

A stalled state estimator (its node hung or its messages lost) must not leave the legs stepping on
an estimate that is half a second old: a swing foot placed from a stale velocity and a stance QP
with a stale attitude bring the robot down within that half second. :class:`StateFallback` keeps a
copy of the estimator's filter (``rtl_sensing.estimator``, the same code and configuration) next to
the leg controller, fed with the IMU and the joints the controller gets anyway, and anchored on
every tick that has an estimate:

- :meth:`imu` per IMU sample (prediction), :meth:`joints` per tick (leg-odometry correction);
- :meth:`anchor` on a tick with an estimate: the filter's velocity, height and position are set to
  the estimate's, so a gap starts from it with no jump;
- :meth:`state` on a tick without one: the filter's estimate (IMU attitude and rates, leg-odometry
  velocity and height, position integrated on from the anchor).

The leg controller then acts with the model acceleration on this state (``state_missing``): the
teacher and the coordinator read the estimator's tracking error, so they are blind too.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from rtl_common.geometry import quat_to_rpy
from rtl_locomotion.state import RobotState
from rtl_sensing.estimator import EstimatorConfig, StateEstimator, load_estimator_config


class StateFallback:
    """A shadow of the state estimator, anchored to the last estimate (see the module docstring)."""

    def __init__(self, cfg: EstimatorConfig | None = None, robot: Any = None) -> None:
        self.filter = StateEstimator(cfg if cfg is not None else load_estimator_config(), robot=robot)
        self.anchored = False
        self.gap_ticks = 0            # ticks served since the last anchor

    def reset(self) -> None:
        self.filter.reset()
        self.anchored = False
        self.gap_ticks = 0

    def imu(self, stamp: float, quat_wxyz: Sequence[float], gyro: Sequence[float], acc: Sequence[float]) -> bool:
        """One IMU sample (stamp s; quaternion w x y z; rad/s; specific force m/s^2, body axes)."""
        return self.filter.predict(stamp, quat_wxyz, gyro, acc)

    def joints(self, stamp: float, q: Sequence[float], dq: Sequence[float], contacts: Sequence[bool]) -> bool:
        """The tick's joints (JOINT_NAMES order, rad, rad/s) and foot contacts (FR, FL, RR, RL)."""
        return self.filter.correct(stamp, q, dq, contacts)

    def anchor(self, state: RobotState) -> None:
        """The estimator's state of this tick: the filter goes on from it."""
        f = self.filter
        v = np.asarray(state.v_world, dtype=float)
        f.x[0:3] = v
        f.x[3] = float(state.height)
        f.xy = np.asarray(state.position, dtype=float)[:2].copy()
        f.initialised = True
        self.anchored = True
        self.gap_ticks = 0

    def state(self, stamp: float) -> RobotState | None:
        """The fallback state for a tick at ``stamp`` (s) without an estimate; None before the first
        anchor (nothing to go on from: the caller keeps its own rule)."""
        if not self.anchored:
            return None
        self.gap_ticks += 1
        est = self.filter.estimate()
        quat = np.asarray(est.quat_wxyz, dtype=float)
        return RobotState(stamp=float(stamp), position=np.asarray(est.position, dtype=float), height=float(est.height),
                          quat_wxyz=quat, rpy=quat_to_rpy(quat), v_world=np.asarray(est.v_world, dtype=float),
                          w_body=np.asarray(est.w_body, dtype=float))
