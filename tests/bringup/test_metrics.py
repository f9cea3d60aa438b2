"""Table-I metric code on hand-made logs: a fall, a collision, partial waypoints, energy."""
from __future__ import annotations

import numpy as np
import pytest

from rtl_bringup.metrics import EpisodeLog, episode_metrics, integrate, motor_power, waypoint_times

WPS = [(1.0, 0.0), (2.0, 0.0), (3.0, 0.0)]


def _log(n: int = 301, dt: float = 0.1, **kw) -> EpisodeLog:
    t = np.arange(n) * dt
    x = 0.1 * t  # 0.1 m/s along x
    pos = np.stack([x, np.zeros(n), np.full(n, 0.3)], axis=1)
    base = dict(t=t, position=pos, height=np.full(n, 0.3), rpy=np.zeros((n, 3)), t_joint=t,
                tau=np.ones((n, 12)), qd=np.zeros((n, 12)), waypoints=WPS,
                reached_times=waypoint_times(t, pos, WPS, radius=0.05))
    base.update(kw)
    return EpisodeLog(**base)


def test_motor_power_by_hand() -> None:
    tau = np.array([[2.0, -1.0] + [0.0] * 10])
    qd = np.array([[3.0, 4.0] + [0.0] * 10])
    # joint 1: 2*3 + 1.3*4 = 11.2; joint 2: -4 + 1.3 = -2.7 -> 0 (no regeneration credit)
    assert motor_power(tau, qd)[0] == pytest.approx(11.2)


def test_energy_integration_and_average_power() -> None:
    log = _log()
    m = episode_metrics(log)
    # constant 12 * 1.3 W from t = 0 to the last waypoint at x = 3 (t = 30 s)
    assert m.num_wp == 3 and m.success and not m.is_fall
    assert m.travel_time == pytest.approx(29.5, abs=0.11)  # reached within 5 cm: x >= 2.95
    assert m.total_energy == pytest.approx(15.6 * m.travel_time, rel=1e-6)
    assert m.avg_power == pytest.approx(15.6, rel=1e-6)
    assert integrate(np.array([0.0, 1.0, 3.0]), np.array([0.0, 2.0, 2.0])) == pytest.approx(5.0)


def test_fall_ends_the_episode_and_fails_it() -> None:
    h = np.full(301, 0.3)
    h[150:] = 0.1  # base drops below 0.15 m at t = 15 s
    m = episode_metrics(_log(height=h))
    assert m.is_fall and m.fall_time == pytest.approx(15.0) and not m.success
    assert m.num_wp == 3  # waypoints reached after a fall still count as reached in the log ...
    tilt = np.zeros((301, 3))
    tilt[100:, 0] = 1.2  # ... and a roll past 1 rad is a fall too
    m = episode_metrics(_log(rpy=tilt))
    assert m.is_fall and m.fall_time == pytest.approx(10.0)
    assert m.total_energy == pytest.approx(15.6 * 10.0, rel=1e-6), "energy stops at the fall"


def test_collision_with_a_rock_is_reported() -> None:
    m = episode_metrics(_log(collisions=[(12.0, "rock_3"), (12.1, "rock_3")]))
    assert m.collision and m.collided_with == ["rock_3"]
    clean = episode_metrics(_log(collisions=[(40.0, "tree_1")]))  # after the episode ended
    assert not clean.collision


def test_partial_waypoints_no_success() -> None:
    log = _log(n=151)  # stops at x = 1.5: only the first waypoint
    m = episode_metrics(log)
    assert m.num_wp == 1 and not m.success and not m.is_fall
    assert m.travel_time == pytest.approx(9.5, abs=0.11)
    slow = episode_metrics(_log(), time_limit=20.0)
    assert not slow.success, "all waypoints, but over the time limit"
