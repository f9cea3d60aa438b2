"""State vector, tracking error, model acceleration, action set, and the controller's action check."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_common.config import ConfigError
from rtl_locomotion.leg_controller import LegController
from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.model_accel import clip_to_action_set, in_action_set, is_valid_action, model_accel
from rtl_locomotion.state import RobotState, desired_state, quat_to_matrix, tracking_error
from rtl_sim_bridge.go2_model import load_robot_config
from rtl_sim_bridge.simulator import GroundTruth


@pytest.fixture(scope="module")
def cfg():
    return load_locomotion_config()


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def test_state_vector_in_the_heading_frame():
    yaw = 0.7
    gt = GroundTruth(stamp=1.5, pos=np.array([1.0, 2.0, 0.31]), quat_wxyz=_yaw_quat(yaw),
                     lin_vel_world=np.array([math.cos(yaw) * 0.4, math.sin(yaw) * 0.4, 0.05]),
                     ang_vel_body=np.array([0.1, -0.2, 0.3]), height=0.29)
    st = RobotState.from_ground_truth(gt)
    s = st.s
    assert s.shape == (10,)
    np.testing.assert_allclose(s[:4], [0.29, 0.0, 0.0, yaw], atol=1e-12)
    np.testing.assert_allclose(s[4:7], [0.4, 0.0, 0.05], atol=1e-12)       # forward in the heading frame
    np.testing.assert_allclose(s[7:], [0.1, -0.2, 0.3], atol=1e-12)          # level body: heading = body
    np.testing.assert_allclose(quat_to_matrix(st.quat_wxyz) @ [1, 0, 0], [math.cos(yaw), math.sin(yaw), 0])
    # pitched body: heading-frame angular velocity is the body one rotated by the pitch
    pitch = 0.3
    st.quat_wxyz = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
    st.rpy = np.array([0.0, pitch, 0.0])
    st.w_body = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(st.w_heading, [math.sin(pitch), 0.0, math.cos(pitch)], atol=1e-12)


def test_desired_state_and_tracking_error(cfg):
    sd = desired_state(0.4, -0.2, cfg)
    np.testing.assert_allclose(sd, [0.30, 0, 0, 0, 0.4, 0, 0, 0, 0, -0.2])
    s = np.array([0.28, 0.1, -0.05, 2.5, 0.3, 0.02, -0.01, 0.2, -0.1, 0.1])
    e = tracking_error(s, sd)
    np.testing.assert_allclose(e, [-0.02, 0.1, -0.05, 0.0, -0.1, 0.02, -0.01, 0.2, -0.1, 0.3])  # e = s - s_d, e_yaw = 0


def test_model_accel_hand_computed(cfg):
    # e = s - s_d: h 2 cm low, rolled +0.1, pitched -0.05, vx 0.1 slow, vy +0.02, vz -0.01,
    # wx 0.2, wy -0.1, wz 0.3 too fast
    e = np.array([-0.02, 0.1, -0.05, 0.0, -0.1, 0.02, -0.01, 0.2, -0.1, 0.3])
    a = model_accel(e, cfg.model_accel, cfg.action_set)
    expected = [
        -10 * -0.1,                 # a_x = Kd (v_d - v)
        -10 * 0.02,                 # a_y
        -50 * -0.02 - 10 * -0.01,   # a_z = Kp (h_d - h) + Kd (0 - vz) = 1.0 + 0.1
        -50 * 0.1 - 10 * 0.2,       # roll: -5 - 2
        -50 * -0.05 - 10 * -0.1,    # pitch: 2.5 + 1
        -0 * 0.0 - 10 * 0.3,        # yaw not regulated, wz error only
    ]
    np.testing.assert_allclose(a, expected)
    # clipped elementwise to A
    big = model_accel(np.array([-1.0, 2.0, 0, 0, -5.0, 0, 0, 0, 0, 0]), cfg.model_accel, cfg.action_set)
    np.testing.assert_allclose(big, [10.0, 0.0, 10.0, -20.0, 0.0, 0.0])
    assert in_action_set(big, cfg.action_set)
    with pytest.raises(ValueError):
        model_accel(np.zeros(9), cfg.model_accel, cfg.action_set)


def test_action_set_and_validity(cfg):
    aset = cfg.action_set
    assert in_action_set(np.array([10.0, -10, 0, 20, -20, 0]), aset)
    assert not in_action_set(np.array([10.01, 0, 0, 0, 0, 0]), aset)
    assert not in_action_set(np.array([0, 0, 0, 0, 0, 20.5]), aset)
    for bad in (np.full(6, np.nan), np.array([0, 0, 0, 0, 0, np.inf]), np.zeros(5), np.zeros((2, 3)), None, "abc",
                [1, 2, 3, 4, 5, "x"]):
        assert not is_valid_action(bad) and not in_action_set(bad, aset)
    np.testing.assert_allclose(clip_to_action_set(np.array([30, -30, 1, 30, -30, 1.0]), aset), [10, -10, 1, 20, -20, 1])


def test_invalid_action_uses_the_model_and_reports_it(cfg):
    robot = load_robot_config()
    ctrl = LegController(cfg, robot)
    gt = GroundTruth(0.0, np.array([0.0, 0.0, 0.31]), _yaw_quat(0.0), np.zeros(3), np.zeros(3), 0.31)
    st = RobotState.from_ground_truth(gt)
    q = np.array(robot.stand_pose)
    contacts = np.ones(4, dtype=bool)
    model = ctrl.model_action(st, 0.4, 0.0)
    np.testing.assert_allclose(model, model_accel(tracking_error(st.s, desired_state(0.4, 0.0, cfg)),
                                                  cfg.model_accel, cfg.action_set))
    for bad in (np.full(6, np.nan), np.zeros(4), np.array([0, 0, 11.0, 0, 0, 0]), None):
        ctrl.reset()
        _, diag = ctrl.step(0.0, st, q, np.zeros(12), contacts, bad, 0.4, 0.0)
        assert diag["action_used"] == "model" and diag["action_rejected"]
        np.testing.assert_allclose(diag["a_desired"], model)
    ctrl.reset()
    good = np.array([0.5, 0, 0.2, 0, 0, 0.1])
    targets, diag = ctrl.step(0.0, st, q, np.zeros(12), contacts, good, 0.4, 0.0)
    assert diag["action_used"] == "given" and diag["action_rejected"] == ""
    np.testing.assert_allclose(diag["a_desired"], good)
    assert targets.names == ctrl.names and all(len(x) == 12 for x in (targets.q, targets.dq, targets.kp,
                                                                      targets.kd, targets.tau_ff))


def test_outputs_respect_limits_for_extreme_inputs(cfg):
    robot = load_robot_config()
    ctrl = LegController(cfg, robot)
    rng = np.random.default_rng(0)
    lim = np.asarray(robot.torque_limits)
    for k in range(40):
        yaw = rng.uniform(-3, 3)
        gt = GroundTruth(0.02 * k, np.array([0.0, 0.0, 0.3]), _yaw_quat(yaw), rng.uniform(-2, 2, 3),
                         rng.uniform(-3, 3, 3), rng.uniform(0.15, 0.4))
        st = RobotState.from_ground_truth(gt)
        q = np.array(robot.stand_pose) + rng.uniform(-0.6, 0.6, 12)
        action = rng.uniform(-1, 1, 6) * [10, 10, 10, 20, 20, 20]
        tg, diag = ctrl.step(0.02 * k, st, q, rng.uniform(-20, 20, 12), rng.random(4) < 0.5, action,
                             rng.uniform(-1, 1), rng.uniform(-1, 1))
        assert np.all(np.abs(tg.tau_ff) <= lim + 1e-12)
        assert np.all(tg.q >= ctrl.geom.q_min - 1e-12) and np.all(tg.q <= ctrl.geom.q_max + 1e-12)
        assert np.all(np.abs(tg.dq) <= ctrl.speed_limits + 1e-12)
        assert all(np.all(np.isfinite(x)) for x in (tg.q, tg.dq, tg.kp, tg.kd, tg.tau_ff))
        assert not diag["safe_hold"]


def test_non_finite_state_gives_a_safe_hold(cfg):
    robot = load_robot_config()
    ctrl = LegController(cfg, robot)
    gt = GroundTruth(0.0, np.array([0.0, 0.0, np.nan]), _yaw_quat(0.0), np.zeros(3), np.zeros(3), np.nan)
    tg, diag = ctrl.step(0.0, RobotState.from_ground_truth(gt), np.array(robot.stand_pose), np.zeros(12),
                         np.ones(4, dtype=bool), np.full(6, np.nan), 0.4, 0.0)
    assert diag["safe_hold"] and diag["action_used"] in ("model", "zero")
    assert all(np.all(np.isfinite(x)) for x in (tg.q, tg.dq, tg.kp, tg.kd, tg.tau_ff))


def test_config_loads_and_rejects_bad_values():
    cfg = load_locomotion_config()
    assert cfg.body.mass == 15.0 and cfg.stance.mu == 0.7 and min(cfg.stance.wrench_weights[3:]) >= 50
    assert cfg.gait.phase_offsets == [0.0, 0.5, 0.5, 0.0] and cfg.gait.frequency == 2.0
    for bad in ({"stance": {"mu": -0.1}}, {"stance": {"fz_min": 200.0, "fz_max": 100.0}},
                {"gait": {"duty": 1.5}}, {"swing": {"unknown_key": 1}},
                {"body": {"inertia": [1, 2, 3, 4, 5, 6, 7, 8, 9]}}):
        with pytest.raises(ConfigError):
            load_locomotion_config(overrides=bad)
