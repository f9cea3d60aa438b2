"""Episode metrics of the paper's Table I (ROS-free), from time series of one run.

Columns: Success (all waypoints, no fall, in time), Is Fall, Collision (a non-foot link touching
an obstacle with > 1 N), Num wp, Travel Time (s, to the last waypoint reached), Avg Power (W),
Total Energy (J = integral of the motor power). Motor power (REFERENCE §4):
``p = sum_j max(tau_j qd_j + k_cu tau_j^2, 0)`` with the copper-loss coefficient k_cu = 1.3.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from rtl_locomotion.student.reward import motor_power_samples as motor_power  # (T, 12) -> (T,), W


def integrate(t: np.ndarray, y: np.ndarray) -> float:
    """Trapezoidal integral of y(t)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


@dataclass
class EpisodeLog:
    """What a run recorded (sim time, s). Heights are above the ground under the robot."""

    t: np.ndarray                   # (T,) base samples
    position: np.ndarray            # (T, 3) world, m
    height: np.ndarray              # (T,) m
    rpy: np.ndarray                 # (T, 3) rad
    t_joint: np.ndarray             # (J,) joint samples
    tau: np.ndarray                 # (J, 12) applied torques, N m
    qd: np.ndarray                  # (J, 12) joint velocities, rad/s
    waypoints: Sequence[Sequence[float]]
    reached_times: list[float] = field(default_factory=list)  # sim time each waypoint was reached
    collisions: list[tuple[float, str]] = field(default_factory=list)  # (time, obstacle name)
    t_start: float = 0.0           # when the episode (walking) started


@dataclass
class EpisodeMetrics:
    success: bool
    is_fall: bool
    fall_time: float | None
    collision: bool
    collided_with: list[str]
    num_wp: int
    travel_time: float
    avg_power: float
    total_energy: float

    def row(self) -> dict:
        return asdict(self)


def detect_fall(t: np.ndarray, height: np.ndarray, rpy: np.ndarray, min_height: float = 0.15,
                max_tilt: float = 1.0) -> float | None:
    """First time the base is below ``min_height`` or |roll|, |pitch| exceed ``max_tilt`` (REFERENCE §1)."""
    bad = (np.asarray(height) < min_height) | (np.abs(np.asarray(rpy)[:, :2]).max(axis=1) > max_tilt)
    idx = np.flatnonzero(bad)
    return float(t[idx[0]]) if len(idx) else None


def episode_metrics(log: EpisodeLog, time_limit: float = float("inf"), min_height: float = 0.15,
                    max_tilt: float = 1.0) -> EpisodeMetrics:
    """Table-I metrics of one episode. Energy and power cover the start to the end of the episode
    (the last waypoint, a fall, or the end of the log, whichever comes first)."""
    fall = detect_fall(log.t, log.height, log.rpy, min_height, max_tilt)
    end = log.t[-1] if len(log.t) else log.t_start
    reached = sorted(log.reached_times)
    n_wp = len(reached)
    done = n_wp == len(log.waypoints)
    if done:
        end = min(end, reached[-1])
    if fall is not None:
        end = min(end, fall)
    travel = (reached[-1] - log.t_start) if n_wp else (end - log.t_start)
    mask = (log.t_joint >= log.t_start) & (log.t_joint <= end + 1e-9)
    power = motor_power(np.atleast_2d(log.tau[mask]), np.atleast_2d(log.qd[mask]))
    energy = integrate(log.t_joint[mask], power)
    duration = max(end - log.t_start, 1e-9)
    names = sorted({name for time, name in log.collisions if log.t_start <= time <= end + 1e-9})
    success = done and fall is None and travel <= time_limit
    return EpisodeMetrics(success=success, is_fall=fall is not None, fall_time=fall, collision=bool(names),
                          collided_with=names, num_wp=n_wp, travel_time=float(travel),
                          avg_power=float(energy / duration), total_energy=float(energy))


def waypoint_times(t: np.ndarray, position: np.ndarray, waypoints: Sequence[Sequence[float]],
                   radius: float = 0.5) -> list[float]:
    """Times the true path first came within ``radius`` of each waypoint, in order."""
    times, k = [], 0
    for ti, p in zip(t, position):
        if k < len(waypoints) and np.hypot(p[0] - waypoints[k][0], p[1] - waypoints[k][1]) <= radius:
            times.append(float(ti))
            k += 1
    return times


def heights_above_ground(position: np.ndarray, ground: Callable[[float, float], float]) -> np.ndarray:
    return np.array([p[2] - ground(p[0], p[1]) for p in position])
