"""Each reward term of REFERENCE §4 against a hand-computed case."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_locomotion.student.config import RewardConfig, load_student_config
from rtl_locomotion.student.reward import TERM_NAMES, Reward, RewardInputs, RewardTerms, motor_power

Z = np.zeros(10)


@pytest.fixture(scope="module")
def reward() -> Reward:
    return Reward(load_student_config().reward)


def e_of(**kw: float) -> np.ndarray:
    names = ("h", "roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz")
    e = np.zeros(10)
    for k, v in kw.items():
        e[names.index(k)] = v
    return e


def only(terms: RewardTerms, name: str, at_rest: bool = True) -> float:
    """The term ``name``; all others must be 0 except the tracking bonuses (5 + 5 at e1 = 0)."""
    d = terms.as_dict()
    for k in TERM_NAMES:
        if k in (name, "track_lin_vel", "track_ang_vel"):
            continue
        assert d[k] == 0.0, k
    return d[name]


def test_term_names():
    assert TERM_NAMES == ("lyapunov", "progress", "waypoint", "goal", "collision", "fall", "energy",
                          "track_lin_vel", "track_ang_vel", "orientation", "height")


def test_P_is_the_reference_matrix(reward):
    P = reward.P
    assert np.allclose(P, P.T)
    np.testing.assert_allclose(np.diag(P), [140.6434, 134.7596, 134.7596, 49.641, 11.1111, 3.3058, 3.6008,
                                            3.6394, 3.6394, 4.3232])
    assert (P[0, 6], P[1, 7], P[2, 8], P[3, 9]) == (5.3276, 6.6219, 6.622, 6.8662)
    assert np.count_nonzero(P) == 10 + 8


def test_lyapunov_term_positive_when_the_lyapunov_value_decreases(reward):
    e = e_of(h=0.1, vz=0.1)
    # e'Pe = 140.6434*0.01 + 3.6008*0.01 + 2*5.3276*0.01 = 1.548994
    assert reward.lyapunov_value(e) == pytest.approx(1.548994)
    t = reward.terms(RewardInputs(e=e, e_next=Z))
    assert only(t, "lyapunov") == pytest.approx(154.8994)
    t = reward.terms(RewardInputs(e=Z, e_next=e))          # growing: negative (and the per-step terms act)
    assert t.lyapunov == pytest.approx(-154.8994)
    e2 = e_of(roll=0.1, wx=-0.2)   # 134.7596*0.01 + 3.6394*0.04 + 2*6.6219*(-0.02) = 1.228296
    assert reward.lyapunov_value(e2) == pytest.approx(1.228296)


def test_progress_positive_when_getting_closer(reward):
    assert only(reward.terms(RewardInputs(e=Z, e_next=Z, d_prev=3.0, d=2.9)), "progress") == pytest.approx(5.0)
    assert reward.terms(RewardInputs(e=Z, e_next=Z, d_prev=2.9, d=3.0)).progress == pytest.approx(-5.0)


def test_waypoint_goal_collision_fall(reward):
    assert only(reward.terms(RewardInputs(e=Z, e_next=Z, waypoint_reached=True)), "waypoint") == 100.0
    assert only(reward.terms(RewardInputs(e=Z, e_next=Z, goal_reached=True)), "goal") == 500.0
    assert only(reward.terms(RewardInputs(e=Z, e_next=Z, collision=True)), "collision") == -100.0
    assert only(reward.terms(RewardInputs(e=Z, e_next=Z, fell=True)), "fall") == -10000.0


def test_waypoint_time_decay_option():
    r = Reward(RewardConfig(waypoint_decay=0.1))
    t = r.terms(RewardInputs(e=Z, e_next=Z, waypoint_reached=True, steps_to_reach=5))
    assert t.waypoint == pytest.approx(100.0 * math.exp(-0.5))


def test_energy_term_non_regenerative(reward):
    tau = np.zeros(12)
    qd = np.zeros(12)
    tau[:2], qd[:2] = [2.0, -1.0], [3.0, 4.0]
    # joint 0: 2*3 + 1.3*4 = 11.2 ; joint 1: -1*4 + 1.3*1 = -2.7 -> 0 (no regeneration)
    assert motor_power(tau, qd) == pytest.approx(11.2)
    t = reward.terms(RewardInputs(e=Z, e_next=Z, joint_torque=tau, joint_velocity=qd))
    assert only(t, "energy") == pytest.approx(-0.56)
    # sub-steps are averaged: (11.2 + 0) / 2
    assert motor_power(np.stack([tau, np.zeros(12)]), np.stack([qd, qd])) == pytest.approx(5.6)
    assert reward.terms(RewardInputs(e=Z, e_next=Z, power=100.0)).energy == pytest.approx(-5.0)


def test_tracking_orientation_height(reward):
    t0 = reward.terms(RewardInputs(e=Z, e_next=Z))
    assert (t0.track_lin_vel, t0.track_ang_vel) == (5.0, 5.0)
    e1 = e_of(vx=0.2, vy=0.1, wz=0.3, roll=0.1, pitch=-0.2, h=-0.04)
    t = reward.terms(RewardInputs(e=e1, e_next=e1))   # same e: no Lyapunov change
    assert t.lyapunov == pytest.approx(0.0)
    assert t.track_lin_vel == pytest.approx(5.0 * math.exp(-0.05 / 0.2))    # |e_v|^2 = 0.04 + 0.01
    assert t.track_ang_vel == pytest.approx(5.0 * math.exp(-0.09 / 0.2))
    assert t.orientation == pytest.approx(-80.0 * 0.05)                     # 0.01 + 0.04
    assert t.height == pytest.approx(-50.0 * 0.04)
    assert t.progress == t.waypoint == t.goal == t.collision == t.fall == t.energy == 0.0


def test_total_is_the_sum_and_call(reward):
    inp = RewardInputs(e=e_of(h=0.1, vz=0.1), e_next=e_of(h=-0.04), d_prev=3.0, d=2.9, waypoint_reached=True,
                       collision=True, power=10.0)
    total, t = reward(inp)
    expected = (100 * (1.548994 - 140.6434 * 0.0016) + 5.0 + 100.0 - 100.0 - 0.5 + 5.0 + 5.0 - 0.0 - 2.0)
    assert total == pytest.approx(expected)
    assert t.as_dict()["total"] == pytest.approx(total)
    with pytest.raises(ValueError):
        reward.terms(RewardInputs(e=np.zeros(9), e_next=Z))
