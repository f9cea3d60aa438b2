"""Run the state estimator in-process on the simulator and compare it with ground truth.

For tests and evaluation only: it reads ``sim.ground_truth()`` (privileged) to score the
estimate; the estimate itself is built from the IMU, joint and contact sensors alone, at the
rates of the simulator's bridge config (``sim.cfg.rates``). The simulator is duck-typed
(``rtl_sim_bridge.simulator.Simulator``), so this module imports nothing of it.

Usage::

    def hold(sim, est):                        # called once per control tick, before stepping
        sim.submit_command(list(t.names), t.q, t.dq, t.kp, t.kd, t.tau_ff)

    run = run_estimator_on_sim(sim, hold, seconds=10.0)
    run.rmse()   # {'h': ..., 'vx': ..., 'vy': ..., 'vz': ..., 'v': ...}
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from rtl_sensing.estimator import StateEstimate, StateEstimator, state_vector

ControllerFn = Callable[[Any, StateEstimate], None]


@dataclass
class EstimatorRun:
    """Samples at every joint-state (correction) instant."""

    t: np.ndarray            # (N,) s
    s_est: np.ndarray        # (N, 10) estimated state vector
    s_true: np.ndarray       # (N, 10) ground truth state vector
    v_est: np.ndarray        # (N, 3) world velocity, m/s
    v_true: np.ndarray       # (N, 3)
    pos_est: np.ndarray      # (N, 3) m
    pos_true: np.ndarray     # (N, 3) m
    n_stance: np.ndarray     # (N,)
    estimator: StateEstimator

    def rmse(self, after: float = 0.0) -> dict[str, float]:
        """RMSE of h (m) and velocities (m/s, heading frame; 'v' = norm of the world error)
        over samples with t >= ``after``."""
        k = self.t >= after
        err = self.s_est[k] - self.s_true[k]
        out = {name: float(np.sqrt(np.mean(err[:, i] ** 2)))
               for name, i in (("h", 0), ("vx", 4), ("vy", 5), ("vz", 6))}
        out["v"] = float(np.sqrt(np.mean(np.sum((self.v_est[k] - self.v_true[k]) ** 2, axis=1))))
        out["xy_drift"] = float(np.linalg.norm(self.pos_est[k][-1, :2] - self.pos_true[k][-1, :2])) if k.any() else 0.0
        return out


def _period_steps(rate_hz: float, dt: float) -> int:
    return max(1, int(round(1.0 / (rate_hz * dt))))


def run_estimator_on_sim(sim: Any, controller_fn: ControllerFn | None, seconds: float,
                         estimator: StateEstimator | None = None,
                         on_estimate: Callable[[StateEstimate], None] | None = None) -> EstimatorRun:
    """Step ``sim`` for ``seconds`` of sim time with the estimator in the loop.

    Each physics step: ``controller_fn(sim, estimate)`` first at control ticks (it submits the
    motor command, seeing only the estimate), then one physics step, then the IMU sample
    (``imu_hz``) -> :meth:`StateEstimator.predict` and the joint/contact sample
    (``joint_states_hz``) -> :meth:`StateEstimator.correct`. ``on_estimate`` sees each
    estimate after a correction. Starts from the simulator's current state; a new estimator
    (from the package YAML and ``sim.robot_cfg``) is reset to the true start x, y.
    """
    if estimator is None:
        estimator = StateEstimator(robot=sim.robot_cfg)
        gt0 = sim.ground_truth()
        estimator.reset(position=gt0.pos[:2], stamp=None)
    rates = sim.cfg.rates
    n_ctrl = int(sim.steps_per_tick)
    n_imu = _period_steps(rates.imu_hz, sim.dt)
    n_leg = _period_steps(rates.joint_states_hz, sim.dt)
    n_steps = int(round(seconds / sim.dt))
    rows_t, rows_se, rows_st, v_e, v_t, p_e, p_t, ns = [], [], [], [], [], [], [], []
    for k in range(n_steps):
        if controller_fn is not None and k % n_ctrl == 0:
            controller_fn(sim, estimator.estimate())
        sim.step(1)
        step = k + 1
        if step % n_imu == 0:
            imu = sim.imu()
            estimator.predict(imu.stamp, imu.quat_wxyz, imu.gyro, imu.acc)
        if step % n_leg == 0:
            q, dq, _ = sim.joint_state()
            contacts, _ = sim.foot_contacts()
            estimator.correct(sim.time, q, dq, contacts)
            est = estimator.estimate()
            gt = sim.ground_truth()
            rows_t.append(sim.time)
            rows_se.append(est.s)
            rows_st.append(state_vector(gt.height, gt.quat_wxyz, gt.lin_vel_world, gt.ang_vel_body))
            v_e.append(est.v_world)
            v_t.append(gt.lin_vel_world)
            p_e.append(est.position)
            p_t.append(gt.pos)
            ns.append(est.n_stance)
            if on_estimate is not None:
                on_estimate(est)
    return EstimatorRun(np.array(rows_t), np.array(rows_se).reshape(-1, 10), np.array(rows_st).reshape(-1, 10),
                        np.array(v_e).reshape(-1, 3), np.array(v_t).reshape(-1, 3),
                        np.array(p_e).reshape(-1, 3), np.array(p_t).reshape(-1, 3), np.array(ns), estimator)
