"""Teacher model, sets, Theorem 2's horizon and the profile validation."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rtl_common.config import ConfigError
from rtl_locomotion.teacher_model import (TeacherModel, best_epsilon, best_gamma, decay_factor, load_teacher_config,
                                          resolve_profile, rotation_rpy, tau_min)


def test_tau_min_matches_hand_calculation() -> None:
    # chi 0.15, alpha 0.8, eps 1: (ln(1 - 2 * 0.0225) - 2 ln 2 - ln 1.15) / ln 0.8
    hand = (math.log(0.955) - 2 * math.log(2.0) - math.log(1.15)) / math.log(0.8)
    assert hand == pytest.approx(7.0452, abs=1e-4)
    assert tau_min(0.15, 0.8, 1.0) == pytest.approx(hand, rel=1e-12)
    assert load_teacher_config("paper").tau_min() == pytest.approx(7.05, abs=0.01)
    # the starting point: chi 0.6, alpha 0.95 -> about 61 at the best epsilon (about 0.9)
    eps, t = best_epsilon(0.6, 0.95)
    assert t == pytest.approx(60.75, abs=0.05) and eps == pytest.approx(0.91, abs=0.01)
    assert all(tau_min(0.6, 0.95, x) >= t - 1e-9 for x in np.linspace(0.1, 1.7, 50))
    assert math.isinf(tau_min(0.6, 0.95, 2.0))          # 1 - (1 + eps) chi^2 <= 0


def test_best_gamma_maximises_the_decay_factor() -> None:
    g = best_gamma(0.92, 0.01)
    best = decay_factor(0.92, 0.01, g)
    assert all(decay_factor(0.92, 0.01, x) <= best + 1e-12 for x in np.linspace(0.01, 2.0, 400))


@pytest.mark.parametrize("disc", ["euler", "zoh"])
def test_model_structure_and_frame_invariance(disc: str) -> None:
    m = TeacherModel(period=0.02, rotate=True, discretization=disc)
    s = np.array([0.31, 0.2, -0.15, 1.1, 0.4, 0.0, 0.0, 0.1, -0.2, 0.3])
    a, b = m.A(s), m.B(s)
    assert a[0, 6] == pytest.approx(0.02) and np.allclose(a[1:4, 7:10], 0.02 * rotation_rpy(0.2, -0.15, 1.1))
    assert np.allclose(b[4:7, 0:3], 0.02 * np.eye(3)) and np.allclose(b[7:10, 3:6], 0.02 * np.eye(3))
    assert (b[0, 2] == pytest.approx(0.0002)) == (disc == "zoh")
    r = rotation_rpy(0.2, -0.15, 1.1)
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    big_s, big_u = m.frame(s)
    z = np.zeros(10)
    assert np.allclose(big_s.T @ m.A(z) @ big_s, a) and np.allclose(big_s.T @ m.B(z) @ big_u, b)


def test_sets_regions() -> None:
    sets = load_teacher_config("default").teacher_sets()
    e = np.zeros(10)
    assert sets.region(e) == "L"
    e[0] = 0.12
    assert sets.region(e) == "S\\L"
    e[0] = 0.16
    assert sets.region(e) == "outside_S"
    e[0] = np.nan
    assert sets.region(e) == "invalid"
    assert sets.in_A(np.array([10, -10, 10, 20, -20, 20.0])) and not sets.in_A(np.array([10.1, 0, 0, 0, 0, 0]))
    assert np.allclose(sets.clip_action(np.array([30, 0, 0, 0, 0, -40.0])), [10, 0, 0, 0, 0, -20])


def test_profiles_load_and_state_their_numbers() -> None:
    d, p = load_teacher_config("default"), load_teacher_config("paper")
    assert d.profile == "default" and p.profile == "paper"
    assert (p.patch.chi, p.patch.theta, p.patch.alpha, p.patch.kappa, p.patch.gamma, p.patch.tau) == \
        (0.15, 0.85, 0.8, 0.01, 1.0, 10)
    assert p.lmi.containment == "paper" and p.model.discretization == "euler"
    assert d.patch.tau >= d.tau_min() and d.patch.theta + d.patch.chi * d.sets.eta < 1
    assert resolve_profile("teacher_paper") == resolve_profile("paper")
    assert resolve_profile(resolve_profile("paper")) == resolve_profile("paper")


def test_validation_theta_chi_eta() -> None:
    with pytest.raises(ConfigError, match=r"theta \+ patch.chi \* sets.eta must be < 1"):
        load_teacher_config("default", {"patch": {"theta": 0.6}})


def test_validation_tau_prints_tau_min() -> None:
    with pytest.raises(ConfigError) as err:
        load_teacher_config("paper", {"patch": {"tau": 7}})
    msg = str(err.value)
    assert "tau_min = 7.045" in msg and "teacher_paper.yaml" in msg and "\n" not in msg


def test_validation_dimensions_and_unknown_keys() -> None:
    with pytest.raises(ConfigError, match="one bound per row"):
        load_teacher_config("default", {"sets": {"c": [0.15]}})
    with pytest.raises(ConfigError, match="unknown key"):
        load_teacher_config("default", {"patch": {"tua": 3}})


def _euler_rates(quat: np.ndarray, w_body: np.ndarray, dt: float = 1e-5) -> np.ndarray:
    """d(roll, pitch, yaw)/dt of a body turning at ``w_body`` (rad/s, body frame), by finite difference of the
    quaternion MuJoCo integrates (in the Euler convention the estimator reports)."""
    from rtl_common.geometry import quat_to_rpy
    q2 = np.array(quat, dtype=float)
    mujoco.mju_quatIntegrate(q2, np.asarray(w_body, dtype=float), dt)
    d = quat_to_rpy(q2) - quat_to_rpy(quat)
    return ((d + math.pi) % (2 * math.pi) - math.pi) / dt


def _attitude_rate_errors(profile: str, yaw_span: float, n: int = 200) -> np.ndarray:
    """Per random state (|roll|, |pitch| <= 0.2 rad, yaw in +-yaw_span, body rates in +-1 rad/s): the larger
    error (rad/s) of the roll and pitch rates that A(s)'s attitude rows predict from the state's angular
    velocity (heading frame, as ``RobotState.s`` has it) against the true Euler rates."""
    from rtl_locomotion.state import RobotState
    model = load_teacher_config(profile).teacher_model()
    rng = np.random.default_rng(3)
    out = []
    for _ in range(n):
        rpy = np.array([*rng.uniform(-0.2, 0.2, 2), rng.uniform(-yaw_span, yaw_span)])
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, rpy, "XYZ")          # Rz(yaw) Ry(pitch) Rx(roll), body -> world
        w_body = rng.uniform(-1.0, 1.0, 3)
        s = RobotState(0.0, np.zeros(3), 0.3, quat, rpy, np.zeros(3), w_body).s
        predicted = model.A(s)[1:4, 7:10] @ s[7:10] / model.period
        out.append(np.abs(predicted - _euler_rates(quat, w_body))[:2].max())
    return np.array(out)


@pytest.mark.parametrize("profile", ["default", "wild"])
def test_attitude_rows_predict_the_euler_rates_at_any_heading(profile: str) -> None:
    # the state's angular velocity is in the heading frame: its map to (roll, pitch, yaw) rates does not
    # depend on yaw, and is the identity to first order in roll and pitch (1 / cos(pitch) <= 1.02 here)
    err = _attitude_rate_errors(profile, math.pi)
    assert err.max() < 0.03, err.max()               # rad/s, against rates up to 1 rad/s per axis


def test_the_papers_rotation_mismaps_heading_frame_rates_once_the_robot_turns() -> None:
    # R(roll, pitch, yaw) turns the heading-frame rates by the heading (and tilts them by roll and pitch):
    # the roll and pitch rates it predicts are off by tenths of a rad/s near yaw 0, by about 1 rad/s at
    # any heading
    near = _attitude_rate_errors("paper", 0.05)
    wide = _attitude_rate_errors("paper", math.pi)
    assert np.median(near) < 0.2 and np.median(wide) > 0.6, (np.median(near), np.median(wide))
