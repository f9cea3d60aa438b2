"""State estimator (rtl_sensing.estimator): kinematics, the Kalman filter on synthetic data, bad
input, and the real simulator (standing, swaying, pushed) against ground truth."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_common.config import ConfigError
from rtl_locomotion.joint_hold import hold_targets, load_joint_hold_config
from rtl_sensing.estimator import (I_VX, I_WZ, I_YAW, EstimatorConfig, LegKinematics, StateEstimator,
                                   desired_state, load_estimator_config, quat_to_matrix, state_vector)
from rtl_sensing.sim_eval import run_estimator_on_sim
from rtl_sim_bridge.go2_model import LEG_NAMES, foot_position, load_robot_config
from rtl_sim_bridge.sim_config import load_sim_config
from rtl_sim_bridge.simulator import Simulator
from rtl_sim_bridge.world import load_world_config

G = 9.81


@pytest.fixture(scope="module")
def robot():
    return load_robot_config()


@pytest.fixture(scope="module")
def kin(robot) -> LegKinematics:
    return LegKinematics.from_robot(robot)


def yaw_quat(yaw: float, roll: float = 0.0) -> np.ndarray:
    """(w, x, y, z) of R = Rz(yaw) Rx(roll)."""
    qz = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qx
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


# ----------------------------------------------------------------------------- config
def test_defaults_are_the_reference_values():
    cfg = load_estimator_config()
    assert cfg.process_noise == pytest.approx([1.42e-5, 1.58e-5, 8.75e-5, 2e-5])
    assert cfg.measurement_noise_scale == pytest.approx(0.03)
    assert cfg.measurement_noise == pytest.approx([0.337, 0.149, 0.684, 0.68])
    assert cfg == EstimatorConfig()   # YAML and code defaults agree


def test_bad_config_is_one_line_error():
    with pytest.raises(ConfigError) as err:
        load_estimator_config(overrides={"process_noise": [1e-5, -1.0, 1e-5, 1e-5]})
    assert "process_noise" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ConfigError):
        load_estimator_config(overrides={"no_such_key": 1})


# ----------------------------------------------------------------------------- kinematics
def test_leg_kinematics_match_the_model_and_finite_differences(robot, kin):
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-1.2, 1.2, 12)
        feet, jac = kin.forward(q)
        for i, leg in enumerate(LEG_NAMES):
            qi = q[3 * i:3 * i + 3]
            np.testing.assert_allclose(feet[i], foot_position(robot, leg, qi), atol=1e-12)
            for j in range(3):
                dq = np.zeros(3)
                dq[j] = 1e-6
                fd = (foot_position(robot, leg, qi + dq) - foot_position(robot, leg, qi - dq)) / 2e-6
                np.testing.assert_allclose(jac[i, :, j], fd, atol=1e-7)


def _ik(kin: LegKinematics, target: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """Newton IK: joint angles putting the four feet at ``target`` (4, 3), trunk frame."""
    q = q0.copy()
    for _ in range(50):
        feet, jac = kin.forward(q)
        err = (target - feet)
        if np.abs(err).max() < 1e-12:
            break
        q = q + np.concatenate([np.linalg.solve(jac[i], err[i]) for i in range(4)])
    return q


def test_leg_odometry_recovers_base_velocity_and_height(robot, kin):
    """Feet fixed in the world, base moving and rotating: leg odometry gives v and h exactly."""
    est = StateEstimator(robot=robot)
    quat = yaw_quat(0.4, roll=0.05)
    rot = quat_to_matrix(quat)
    v = np.array([0.35, -0.12, 0.05])
    w_body = np.array([0.1, -0.2, 0.3])
    q_stand = np.asarray(robot.stand_pose, dtype=float)
    feet_body, _ = kin.forward(q_stand)
    base = np.array([1.0, 2.0, 0.31])
    feet_world = base + feet_body @ rot.T
    feet_world[:, 2] = kin.foot_radius           # ground at z = 0 under the foot spheres
    target = (feet_world - base) @ rot           # trunk frame
    q = _ik(kin, target, q_stand)
    feet, jac = kin.forward(q)
    # Foot velocity relative to the base in the trunk frame: d/dt (R' (f - b)) = -w x p - R' v.
    p_dot = -np.cross(w_body, feet) - rot.T @ v
    dq = np.concatenate([np.linalg.solve(jac[i], p_dot[i]) for i in range(4)])
    est.predict(0.0, quat, w_body, rot.T @ np.array([0, 0, G]))
    v_meas, h_meas, n = est.leg_measurement(q, dq, [True] * 4)
    assert n == 4
    np.testing.assert_allclose(v_meas, v, atol=1e-9)
    assert h_meas == pytest.approx(base[2], abs=1e-9)


# ----------------------------------------------------------------------------- synthetic filter
def test_constant_velocity_with_noise_converges(robot):
    """IMU at 100 Hz (noise + bias), measurements at 50 Hz (noise): converges from rest, small RMSE."""
    cfg = load_estimator_config(overrides={"init_from_first_measurement": False})
    est = StateEstimator(cfg, robot=robot)
    rng = np.random.default_rng(0)
    v_true = np.array([0.4, -0.15, 0.0])
    h_true = 0.30
    quat = yaw_quat(0.3)
    rot = quat_to_matrix(quat)
    acc_bias = np.array([0.02, -0.02, 0.01])
    errs = []
    for k in range(1, 1001):                 # 10 s
        t = 0.01 * k
        acc = rot.T @ np.array([0.0, 0.0, G]) + acc_bias + rng.normal(0, 0.05, 3)
        assert est.predict(t, quat, rng.normal(0, 0.005, 3), acc)
        if k % 2 == 0:
            est.update_measurement(t, v_true + rng.normal(0, 0.05, 3), h_true + rng.normal(0, 0.005), 4)
        if t >= 3.0:
            e = est.estimate()
            errs.append(np.concatenate([e.v_world - v_true, [e.height - h_true]]))
    rmse = np.sqrt(np.mean(np.square(errs), axis=0))
    assert rmse[:3].max() < 0.03, rmse
    assert rmse[3] < 0.01, rmse
    e = est.estimate()
    assert e.position[:2] == pytest.approx(v_true[:2] * 10.0, abs=0.15)   # integrated x, y
    assert e.position[2] == pytest.approx(e.height)


def test_state_vector_heading_frame_and_error():
    yaw = 0.8
    quat = yaw_quat(yaw)
    v_world = np.array([math.cos(yaw), math.sin(yaw), 0.0]) * 0.4     # 0.4 m/s straight ahead
    s = state_vector(0.31, quat, v_world, [0.0, 0.0, 0.25])
    assert s[I_YAW] == pytest.approx(yaw)
    assert s[4:7] == pytest.approx([0.4, 0.0, 0.0], abs=1e-12)
    assert s[I_WZ] == pytest.approx(0.25)
    sd = desired_state(0.4, 0.1, 0.30)
    assert list(sd) == [0.30, 0, 0, 0, 0.4, 0, 0, 0, 0, 0.1]
    est = StateEstimator()
    est.predict(0.0, quat, [0.0, 0.0, 0.25], [0.0, 0.0, G])
    est.update_measurement(0.0, v_world, 0.31)
    e, s_d = est.estimate().error(0.4, 0.1)
    assert e[I_YAW] == 0.0
    assert e[0] == pytest.approx(0.01) and e[I_VX] == pytest.approx(0.0, abs=1e-9)
    assert e[I_WZ] == pytest.approx(0.15)
    assert s_d[I_VX] == 0.4


# ----------------------------------------------------------------------------- bad input
def test_bad_imu_samples_are_skipped_and_counted(robot):
    est = StateEstimator(robot=robot)
    up = [0.0, 0.0, G]
    assert est.predict(0.00, [1, 0, 0, 0], [0, 0, 0], up)
    assert not est.predict(0.01, [1, 0, 0, 0], [0, 0, 0], [0.0, math.nan, G])
    assert not est.predict(0.01, [math.nan, 0, 0, 0], [0, 0, 0], up)
    assert not est.predict(0.01, [0, 0, 0, 0], [0, 0, 0], up)
    assert not est.predict(0.00, [1, 0, 0, 0], [0, 0, 0], up)           # does not advance
    assert "advance" in est.last_reason
    assert est.counters.imu_rejected == 3 and est.counters.imu_out_of_order == 1
    assert np.isfinite(est.x).all()
    assert est.predict(1.00, [1, 0, 0, 0], [0, 0, 0], up)               # a 1 s gap: clipped
    assert est.counters.imu_gaps == 1 and "gap" in est.last_reason
    assert np.isfinite(est.estimate().v_world).all()


def test_the_attitude_is_stale_once_the_imu_is_older_than_its_timeout(robot):
    est = StateEstimator(robot=robot)
    assert est.cfg.imu_timeout_s == pytest.approx(0.25)
    stand = load_robot_config().stand_pose
    est.correct(0.5, stand, [0.0] * 12, [True] * 4)
    assert not est.estimate().attitude_stale           # no sample yet: not judged here (the health check is)
    est.predict(1.0, [1, 0, 0, 0], [0, 0, 0], [0.0, 0.0, G])
    est.correct(1.25, stand, [0.0] * 12, [True] * 4)
    assert est.imu_age(1.25) == pytest.approx(0.25) and not est.estimate().attitude_stale
    est.correct(1.26, stand, [0.0] * 12, [True] * 4)   # the joints go on, the IMU does not
    assert est.estimate().attitude_stale and est.attitude_stale(1.26)
    est.predict(1.27, [1, 0, 0, 0], [0, 0, 0], [0.0, 0.0, G])
    assert not est.estimate().attitude_stale           # the flag itself is not latched (the legs' stop is)
    never = StateEstimator(EstimatorConfig(imu_timeout_s=0.0), robot=robot)
    never.predict(1.0, [1, 0, 0, 0], [0, 0, 0], [0.0, 0.0, G])
    assert not never.attitude_stale(100.0)


def test_no_stance_predicts_only_and_bad_joints_are_rejected(robot):
    est = StateEstimator(robot=robot)
    q = np.asarray(robot.stand_pose, dtype=float)
    est.predict(0.0, [1, 0, 0, 0], [0, 0, 0], [0, 0, G])
    assert est.correct(0.0, q, np.zeros(12), [True] * 4)
    h0 = est.estimate().height
    est.predict(0.01, [1, 0, 0, 0], [0, 0, 0], [1.0, 0, G])      # 1 m/s^2 forward
    assert not est.correct(0.01, q, np.zeros(12), [False] * 4)
    assert est.counters.no_stance == 1 and "predict only" in est.last_reason
    assert est.estimate().v_world[0] == pytest.approx(0.01)     # the prediction stands
    bad = q.copy()
    bad[4] = math.nan
    assert not est.correct(0.02, bad, np.zeros(12), [True] * 4)
    assert not est.correct(0.02, q[:6], np.zeros(12), [True] * 4)
    assert est.counters.leg_rejected == 2
    assert est.estimate().height == pytest.approx(h0, abs=1e-3)


# ----------------------------------------------------------------------------- real simulator
def _sim(pushes: list | None = None) -> Simulator:
    world_cfg = load_world_config("wild", overrides={"pushes": pushes or []})
    return Simulator(load_sim_config(overrides={"camera_enabled": False}), world_cfg=world_cfg)


def test_estimator_on_the_simulator_standing():
    sim = _sim()
    t = hold_targets(load_joint_hold_config(), sim.robot_cfg)

    def hold(sim, est):
        sim.submit_command(list(t.names), t.q, t.dq, t.kp, t.kd, t.tau_ff)

    run = run_estimator_on_sim(sim, hold, 4.0)
    r = run.rmse(after=0.5)
    assert r["h"] <= 0.02 and r["v"] <= 0.08, r
    assert run.n_stance[run.t >= 0.5].min() >= 3       # (the first sample: still dropping onto the feet)
    assert run.estimator.counters.imu_rejected == 0


def test_estimator_on_the_simulator_swaying_and_pushed():
    """Joint hold with squats, fore-aft and sideways sway, and a 40 N lateral push: the base
    moves (|v| up to ~0.2 m/s, h over ~7 cm) while the feet stay down."""
    sim = _sim(pushes=[{"time_s": 5.0, "force_n": [0.0, 40.0, 0.0], "duration_s": 0.2}])
    t = hold_targets(load_joint_hold_config(), sim.robot_cfg)

    def sway(sim, est):
        time = sim.time
        on = min(max(time - 1.0, 0.0), 1.0)
        squat = on * 0.1 * math.sin(2 * math.pi * 0.8 * time)
        lean = on * 0.08 * math.sin(2 * math.pi * 0.5 * time)
        q = t.q.copy().reshape(4, 3)
        q[:, 1] += squat + lean
        q[:, 2] -= 2 * squat
        q[:, 0] += on * 0.05 * math.sin(2 * math.pi * 0.6 * time)
        sim.submit_command(list(t.names), q.ravel(), t.dq, t.kp, t.kd, t.tau_ff)

    run = run_estimator_on_sim(sim, sway, 8.0)
    assert run.s_true[:, 0].max() - run.s_true[:, 0].min() > 0.05        # it did move
    assert np.abs(run.v_true).max() > 0.1
    r = run.rmse(after=0.5)
    assert r["h"] <= 0.02, r
    assert r["v"] <= 0.08 and r["vx"] <= 0.08, r
    assert not sim.fallen()


def test_first_measurement_from_one_leg_sets_the_height_not_the_velocity(robot):
    """One just-landed foot reads the landing's joint rates, not the base's velocity: the first
    measurement takes its height, and its velocity only with ``init_velocity_legs`` stance legs."""
    est = StateEstimator(load_estimator_config(), robot=robot)
    quat = yaw_quat(0.0)
    est.predict(0.00, quat, np.zeros(3), np.array([0.0, 0.0, G]))
    est.predict(0.01, quat, np.zeros(3), np.array([0.5, 0.0, G]))      # the IMU: vx 0.005 m/s
    v_before = est.estimate().v_world.copy()
    assert est.update_measurement(0.01, [-0.6, 0.6, -0.2], 0.37, n_stance=1)
    e = est.estimate()
    assert e.initialised and e.height == pytest.approx(0.37)
    np.testing.assert_array_equal(e.v_world, v_before)                # the foot's velocity is not taken
    assert "height only" in est.last_reason
    assert e.covariance[3, 3] == pytest.approx(est.R[3, 3]) and not e.covariance[3, :3].any()
    full = StateEstimator(load_estimator_config(), robot=robot)
    assert full.update_measurement(0.01, [0.1, 0.0, 0.0], 0.30, n_stance=3)
    assert full.estimate().v_world == pytest.approx([0.1, 0.0, 0.0])   # enough legs: both are taken


def test_the_walking_start_reads_no_false_velocity():
    """The walking controller lands the robot from its 5 mm start drop on one foot first. The estimate
    at the landing stays within 0.3 m/s of the true velocity; taking that foot's velocity as the first
    measurement (``init_velocity_legs: 1``, the behaviour before) read about 0.7 m/s, which put e outside
    S at tick 1 and started the teacher on a velocity that was not there."""
    from rtl_bringup.fast_loop import FastLoop, LoopOptions

    def worst_error(cfg_overrides: dict) -> float:
        loop = FastLoop(LoopOptions(world="flat", seed=0, navigation=False, teacher=False, max_time_s=1.0), None)
        try:
            loop.estimator.cfg = load_estimator_config(overrides=cfg_overrides)
            loop.reset(0)
            worst = 0.0
            while loop.sim.time < 0.5:
                loop.step()
                err = loop.estimator.estimate().v_world - loop.sim.ground_truth().lin_vel_world
                worst = max(worst, float(np.abs(err).max()))
            return worst
        finally:
            loop.close()

    assert worst_error({}) < 0.3
    assert worst_error({"init_velocity_legs": 1}) > 0.5
