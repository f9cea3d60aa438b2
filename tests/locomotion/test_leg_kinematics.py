"""Analytic leg IK/FK, the controller's MuJoCo copy, foot Jacobians and leg gravity torques."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rtl_locomotion.kinematics import KinematicModel
from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.state import quat_to_matrix
from rtl_locomotion.swing import LegGeometry, leg_fk, leg_ik, leg_jacobian
from rtl_sim_bridge.go2_model import LEG_NAMES, foot_position, load_robot_config


@pytest.fixture(scope="module")
def robot():
    return load_robot_config()


@pytest.fixture(scope="module")
def geom(robot):
    return LegGeometry.from_robot(robot)


@pytest.fixture(scope="module")
def kin(robot):
    return KinematicModel(robot, load_locomotion_config().body.gravity)


def _random_leg_angles(geom, leg, rng, n):
    """Joint angles inside the ranges, away from the knee-straight and folded extremes."""
    sl = slice(3 * leg, 3 * leg + 3)
    lo, hi = geom.q_min[sl].copy(), geom.q_max[sl].copy()
    lo[0], hi[0] = -0.6, 0.6            # abduction
    lo[1], hi[1] = -0.8, 1.8            # thigh: legs below the body
    hi[2] = -0.9                        # calf: bent (the IK's knee-backward branch)
    return rng.uniform(lo, hi, (n, 3))


def test_geometry_from_the_robot_description(robot, geom):
    assert geom.l1 == pytest.approx(0.0955) and geom.l2 == pytest.approx(0.213) and geom.l3 == pytest.approx(0.213)
    for i, leg in enumerate(LEG_NAMES):
        for q in ([0.0, 0.0, 0.0], robot.poses.stand, [0.3, -0.4, -2.0]):
            np.testing.assert_allclose(leg_fk(geom, i, np.array(q)), foot_position(robot, leg, q), atol=1e-12)


def test_ik_round_trips_with_fk_below_1mm(geom):
    rng = np.random.default_rng(0)
    cfg = load_locomotion_config().swing
    worst, count = 0.0, 0
    for leg in range(4):
        for q in _random_leg_angles(geom, leg, rng, 400):
            p = leg_fk(geom, leg, q)
            q_ik, reachable = leg_ik(geom, leg, p, cfg.min_leg_length, cfg.max_leg_length_ratio)
            if not reachable:
                continue                 # outside the usable shell (clamped by design)
            count += 1
            worst = max(worst, float(np.linalg.norm(leg_fk(geom, leg, q_ik) - p)))
            assert q_ik[2] < 0.0
    assert count > 1400
    assert worst < 1e-3, worst
    # an unreachable target is projected, flagged, and still gives finite angles
    q_far, ok = leg_ik(geom, 0, geom.hips[0] + np.array([0.0, -0.0955, -1.0]), cfg.min_leg_length,
                       cfg.max_leg_length_ratio)
    assert not ok and np.all(np.isfinite(q_far))


def test_fk_matches_the_mujoco_copy_below_1mm(geom, kin):
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = np.concatenate([_random_leg_angles(geom, leg, rng, 1)[0] for leg in range(4)])
        kin.update(np.array([1.0, 0.0, 0.0, 0.0]), q)
        for leg in range(4):
            p = leg_fk(geom, leg, q[3 * leg:3 * leg + 3])
            assert np.linalg.norm(kin.foot_pos[leg] - p) < 1e-3
            np.testing.assert_allclose(kin.foot_jac[leg], leg_jacobian(geom, leg, q[3 * leg:3 * leg + 3]), atol=1e-9)


def test_copy_uses_the_estimated_orientation_world_aligned(geom, kin):
    rng = np.random.default_rng(2)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    rot = quat_to_matrix(quat)
    q = np.concatenate([_random_leg_angles(geom, leg, rng, 1)[0] for leg in range(4)])
    kin.update(quat, q)
    for leg in range(4):
        ql = q[3 * leg:3 * leg + 3]
        np.testing.assert_allclose(kin.foot_pos[leg], rot @ leg_fk(geom, leg, ql), atol=1e-9)
        np.testing.assert_allclose(kin.foot_jac[leg], rot @ leg_jacobian(geom, leg, ql), atol=1e-9)
    assert kin.joint_jacobian().shape == (12, 12)


def test_jacobian_matches_finite_differences(geom):
    rng = np.random.default_rng(3)
    eps = 1e-6
    for leg in range(4):
        q = _random_leg_angles(geom, leg, rng, 1)[0]
        num = np.column_stack([(leg_fk(geom, leg, q + eps * e) - leg_fk(geom, leg, q - eps * e)) / (2 * eps)
                               for e in np.eye(3)])
        np.testing.assert_allclose(leg_jacobian(geom, leg, q), num, atol=1e-7)


def test_gravity_torques_match_mujoco_rne(robot, kin):
    rng = np.random.default_rng(4)
    m, d = kin.model, mujoco.MjData(kin.model)
    for _ in range(10):
        quat = np.array([1.0, *rng.uniform(-0.2, 0.2, 3)])
        quat /= np.linalg.norm(quat)
        q = np.array(robot.stand_pose) + rng.uniform(-0.3, 0.3, 12)
        kin.update(quat, q)
        d.qpos[:] = 0.0
        d.qpos[3:7] = quat
        d.qpos[7:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        bias = np.zeros(m.nv)
        mujoco.mj_rne(m, d, 0, bias)            # gravity-only generalized forces at rest
        np.testing.assert_allclose(kin.gravity_torques, bias[6:], atol=1e-9)
    assert kin.total_mass == pytest.approx(robot.total_mass)
