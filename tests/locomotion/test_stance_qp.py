"""Stance-force distribution: the OSQP QP and the closed-form alternative."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.stance_lsq import StanceLSQ
from rtl_locomotion.stance_qp import StanceQP
from rtl_locomotion.state import quat_to_matrix
from rtl_locomotion.wrench import RigidBody, wrench_matrix

NOMINAL = np.array([[0.19, -0.14, -0.30], [0.19, 0.14, -0.30], [-0.19, -0.14, -0.30], [-0.19, 0.14, -0.30]])
N_CASES = 300


@pytest.fixture(scope="module")
def cfg():
    return load_locomotion_config()


def _quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def _cases(seed: int = 0):
    """Random feet (around a stance, rotated by the body attitude), attitudes, actions, masks."""
    rng = np.random.default_rng(seed)
    for k in range(N_CASES):
        rot = quat_to_matrix(_quat(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-math.pi, math.pi)))
        r = (rot @ (NOMINAL + rng.uniform(-0.08, 0.08, (4, 3))).T).T
        scale = rng.choice([0.1, 1.0])            # gentle and extreme actions (whole action set)
        a = scale * rng.uniform(-1, 1, 6) * np.array([10, 10, 10, 20, 20, 20])
        mask = np.array([(k >> b) & 1 for b in range(4)], dtype=bool) if k < 16 else rng.random(4) < 0.6
        yield r, a, mask, rot


def _objective(cfg, amat, b, f):
    w = np.asarray(cfg.stance.wrench_weights) ** 2
    res = amat @ f.reshape(-1) - b
    return float(res @ (w * res) + cfg.stance.regularization * f.reshape(-1) @ f.reshape(-1))


def _check_constraints(cfg, f, mask):
    st = cfg.stance
    loaded, free = f[mask], f[~mask]
    assert np.all(free == 0.0), "unloaded feet must carry exactly zero force"
    if len(loaded):
        assert np.all(loaded[:, 2] >= st.fz_min - 1e-9) and np.all(loaded[:, 2] <= st.fz_max + 1e-9)
        assert np.all(np.abs(loaded[:, 0]) <= st.mu * loaded[:, 2] + 1e-9)
        assert np.all(np.abs(loaded[:, 1]) <= st.mu * loaded[:, 2] + 1e-9)


def test_qp_satisfies_friction_pyramid_and_bounds(cfg):
    qp = StanceQP(cfg.stance, cfg.body)
    statuses, projections = [], []
    for r, a, mask, rot in _cases():
        res = qp.solve(r, a, mask, rot, rot)
        _check_constraints(cfg, res.forces, mask)
        statuses.append(res.status)
        if mask.any():
            projections.append(res.projection)
    solved = sum(s in ("solved", "solved inaccurate") for s in statuses)
    assert solved >= 0.98 * sum(s != "no_stance" for s in statuses)
    # OSQP's own iterate is already (nearly) feasible: the exact projection only polishes it
    assert np.percentile(projections, 95) < 0.1 and max(projections) < 2.0


def test_closed_form_satisfies_constraints_and_qp_optimum_is_no_worse(cfg):
    """The clipped closed form is feasible, so the QP optimum is at least as good; the real-time
    settings (warm-started, loose tolerances) stay close to a tightly solved reference."""
    qp = StanceQP(cfg.stance, cfg.body)
    lsq = StanceLSQ(cfg.stance, cfg.body)
    tight = load_locomotion_config(overrides={"stance": {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iter": 100000}})
    ref = StanceQP(tight.stance, tight.body)
    gaps, better = [], 0
    for r, a, mask, rot in _cases(seed=1):
        if not mask.any():
            continue
        f_qp, f_lsq, f_ref = (s.solve(r, a, mask, rot, rot) for s in (qp, lsq, ref))
        _check_constraints(cfg, f_lsq.forces, mask)
        _check_constraints(cfg, f_ref.forces, mask)
        amat, b = wrench_matrix(r), f_qp.wrench_desired
        j_qp, j_lsq, j_ref = (_objective(cfg, amat, b, f.forces) for f in (f_qp, f_lsq, f_ref))
        assert f_ref.status == "solved"
        assert j_ref <= j_lsq * (1 + 1e-6) + 1e-6, (j_ref, j_lsq)
        gaps.append((j_qp - j_ref) / max(j_ref, 1.0))
        better += j_ref < j_lsq * (1 - 1e-3)
    assert better > 0.1 * len(gaps)          # clipping the closed form does cost, often
    assert np.median(gaps) < 1e-3 and np.percentile(gaps, 95) < 0.05 and max(gaps) < 0.25


def test_four_feet_zero_acceleration_hold_the_weight(cfg):
    qp = StanceQP(cfg.stance, cfg.body)
    eye = np.eye(3)
    for _ in range(3):  # also warm-started repeats
        res = qp.solve(NOMINAL, np.zeros(6), np.ones(4, dtype=bool), eye, eye)
        total = res.forces.sum(axis=0)
        weight = cfg.body.mass * cfg.body.gravity
        assert abs(total[2] - weight) < 0.01 * weight
        assert np.all(np.abs(total[:2]) < 0.01 * weight)
        assert res.status == "solved"
    np.testing.assert_allclose(res.a_achieved, np.zeros(6), atol=0.05)


def test_swing_feet_get_zero_force_and_no_stance_is_reported(cfg):
    qp = StanceQP(cfg.stance, cfg.body)
    eye = np.eye(3)
    res = qp.solve(NOMINAL, np.array([1.0, 0, 0, 0, 0, 0]), np.array([True, False, False, True]), eye, eye)
    assert np.all(res.forces[[1, 2]] == 0.0) and np.all(res.forces[[0, 3], 2] > 0)
    res = qp.solve(NOMINAL, np.zeros(6), np.zeros(4, dtype=bool), eye, eye)
    assert res.status == "no_stance" and np.all(res.forces == 0.0)
    res = qp.solve(NOMINAL * np.nan, np.zeros(6), np.ones(4, dtype=bool), eye, eye)
    assert res.status == "invalid_input" and np.all(res.forces == 0.0)
    # the solver is untouched by the bad input: the next solve is fine
    assert qp.solve(NOMINAL, np.zeros(6), np.ones(4, dtype=bool), eye, eye).status == "solved"


def test_achieved_acceleration_is_what_the_forces_realise(cfg):
    qp = StanceQP(cfg.stance, cfg.body)
    body = RigidBody(cfg.body)
    for r, a, mask, rot in list(_cases(seed=2))[:50]:
        res = qp.solve(r, a, mask, rot, rot)
        wrench = wrench_matrix(r) @ res.forces.reshape(-1)
        np.testing.assert_allclose(res.wrench_achieved, wrench)
        np.testing.assert_allclose(body.desired_wrench(res.a_achieved, rot, rot), wrench, atol=1e-8)
        np.testing.assert_allclose(res.a_desired, a)


def test_qp_keeps_fixed_sparsity_and_updates_in_place(cfg):
    qp = StanceQP(cfg.stance, cfg.body)
    solver = qp.solver
    eye = np.eye(3)
    for r, a, mask, rot in list(_cases(seed=3))[:20]:
        qp.solve(r, a, mask, rot, rot)
    assert qp.solver is solver                       # set up once
    assert len(qp._p_rows) == 12 * 13 // 2            # dense upper triangle, fixed pattern
    assert qp.solve(NOMINAL, np.zeros(6), np.ones(4, dtype=bool), eye, eye).iterations < 200


def test_friction_coefficient_can_change_in_place(cfg):
    qp = StanceQP(cfg.stance, cfg.body)
    solver = qp.solver
    eye = np.eye(3)
    a = np.array([3.0, 2.0, 0.0, 0.0, 0.0, 0.0])        # asks for more than mu 0.2 allows
    qp.set_mu(0.2)
    res = qp.solve(NOMINAL, a, np.ones(4, dtype=bool), eye, eye)
    f = res.forces
    assert qp.solver is solver and res.status in ("solved", "solved inaccurate")
    assert np.all(np.abs(f[:, :2]) <= 0.2 * f[:, 2:3] + 1e-9)
    assert res.projection < 0.5                          # OSQP itself used the new pyramid
    qp.set_mu(cfg.stance.mu)
    f = qp.solve(NOMINAL, a, np.ones(4, dtype=bool), eye, eye).forces
    assert np.abs(f[:, :2]).max() > 0.2 * f[:, 2].min()  # the wider pyramid is used again
