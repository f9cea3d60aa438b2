"""Patch LMI properties over hundreds of states in L's margin (seeded sweeps and hypothesis).

Everything asserted here is recomputed in the test from the definitions (paper Theorem 1 and
Definition 2), not taken from the teacher's own check.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtl_locomotion.teacher import (Gain, PatchLMI, ReducedPatchLMI, check_certificate, lmi_blocks, make_solver,
                                    solve_patch)
from rtl_locomotion.teacher_model import I_YAW, load_teacher_config

CFG = load_teacher_config("default")
MODEL, SETS = CFG.teacher_model(), CFG.teacher_sets()
SOLVER = make_solver(CFG)
S_D = np.array([0.30, 0, 0, 0, 0.4, 0, 0, 0, 0, 0.0])


def margin_state(rng: np.random.Generator, attitude: float = 0.15, rates: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """A state of S \\ L: one or both safety rows in the band, the rest random within small bounds."""
    e = np.zeros(10)
    f = rng.uniform(-0.7, 0.7, 2)
    band = rng.integers(0, 3)                              # 0: h in band, 1: vx, 2: both
    for i in ([0] if band == 0 else [1] if band == 1 else [0, 1]):
        f[i] = rng.choice([-1, 1]) * rng.uniform(0.701, 0.985)
    e[0], e[4] = f[0] * SETS.c[0], f[1] * SETS.c[1]
    e[1:3] = rng.uniform(-attitude, attitude, 2)
    e[5:7] = rng.uniform(-0.05, 0.05, 2)
    e[7:10] = rng.uniform(-rates, rates, 3)
    s = S_D + e
    s[I_YAW] = rng.uniform(-math.pi, math.pi)
    return e, s


def independent_lmis_hold(gain: Gain, s: np.ndarray, e: np.ndarray, e_star: np.ndarray) -> bool:
    """The five LMIs of Theorem 1 at A(s), B(s), written out again (Schur containment)."""
    p = CFG.patch
    A, B = MODEL.A(s), MODEL.B(s)
    Q, R, T = gain.Q, gain.R, gain.T
    eh = e - e_star
    cb = SETS.C / (p.theta * SETS.c)[:, None]
    db = SETS.D / SETS.d[:, None]
    a = p.alpha - (1 + 1 / p.gamma) * p.kappa
    mats = [np.block([[Q, R.T], [R, T]]), np.eye(2) - cb @ Q @ cb.T, np.eye(6) - db @ T @ db.T,
            np.block([[np.ones((1, 1)), eh[None]], [eh[:, None], Q]]),
            np.block([[a * Q, (A @ Q + B @ R).T], [A @ Q + B @ R, Q / (1 + p.gamma)]])]
    return all(np.linalg.eigvalsh((m + m.T) / 2)[0] > 0 for m in mats)


def nominal_definition2(gain: Gain, s: np.ndarray, e: np.ndarray, e_star: np.ndarray, tau: int) -> bool:
    """Simulate the error itself on the nominal model, e(t+1) = A(s(k)) e(t) + B a(t) with
    a(t) = F (e(t) - e*): e in S for the window, a in A, e(k + tau) in L (Definition 2 i-iii)."""
    A, B, F = MODEL.A(s), MODEL.B(s), gain.F
    x = e.copy()
    for t in range(tau):
        a = F @ (x - e_star)
        if not SETS.in_A(a):
            return False
        x = A @ x + B @ a
        if not SETS.in_S(x):
            return False
    return SETS.in_L(x)


def test_every_accepted_gain_passes_the_certificate_and_definition2() -> None:
    """Seeded sweep: 300 states in L's margin (attitude, rates, yaw all random)."""
    rng = np.random.default_rng(2024)
    certified = 0
    n = 300
    for _ in range(n):
        e, s = margin_state(rng)
        e_star = SETS.patch_centre(e, CFG.patch.chi)
        out = solve_patch(SOLVER, CFG, s, e, e_star, CFG.patch.tau, budget_s=1.0)
        if out.check is None or not out.check.certified:
            continue
        certified += 1
        g = out.result.gain
        assert independent_lmis_hold(g, s, e, e_star)
        assert float((e - e_star) @ np.linalg.solve(g.Q, e - e_star)) < 1.0
        assert nominal_definition2(g, s, e, e_star, CFG.patch.tau)
    assert certified >= 0.97 * n, f"only {certified}/{n} certified"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fh=st.floats(0.701, 0.99), fv=st.floats(-0.99, 0.99), roll=st.floats(-0.2, 0.2),
       pitch=st.floats(-0.2, 0.2), yaw=st.floats(-3.1, 3.1), sign=st.sampled_from([-1.0, 1.0]))
def test_hypothesis_h_band(fh: float, fv: float, roll: float, pitch: float, yaw: float, sign: float) -> None:
    """The binding channel: e_h anywhere in the band, any e_vx in S, attitude in +-0.2 rad."""
    e = np.zeros(10)
    e[0], e[4], e[1], e[2] = sign * fh * 0.15, fv * 0.4, roll, pitch
    s = S_D + e
    s[I_YAW] = yaw
    e_star = SETS.patch_centre(e, CFG.patch.chi)
    out = solve_patch(SOLVER, CFG, s, e, e_star, CFG.patch.tau, budget_s=1.0)
    if out.check is not None and out.check.certified:
        g = out.result.gain
        assert independent_lmis_hold(g, s, e, e_star)
        assert nominal_definition2(g, s, e, e_star, CFG.patch.tau)


def test_reduced_problem_equals_full_problem() -> None:
    """The reduced form (frame change, symmetries, T eliminated) has the full problem's optimum."""
    full, red = PatchLMI(CFG), ReducedPatchLMI(CFG)
    rng = np.random.default_rng(7)
    for _ in range(3):
        e, s = margin_state(rng)
        e_star = CFG.patch.chi * e
        rf = full.solve(s, e, e_star, time_limit_s=5.0)
        rr = red.solve(s, e, e_star, time_limit_s=5.0, couple_threshold=0.0)
        assert rf.status == rr.status == "solved"
        assert rr.beta == pytest.approx(rf.beta, abs=5e-3)


def test_a_problem_keeps_its_solver_and_solves_as_a_fresh_one_would() -> None:
    """A block structure's Clarabel solver is set up once and only its ``b`` changes: solving a sequence of
    states on one instance gives, to the bit, the gains a fresh instance per state gives (no history)."""
    rng = np.random.default_rng(11)
    reused = ReducedPatchLMI(CFG)
    for _ in range(8):
        e, s = margin_state(rng)
        e_star = CFG.patch.chi * e
        for thr, split in ((100.0, False), (0.2, True), (0.0, False)):
            kept = reused.solve(s, e, e_star, time_limit_s=5.0, couple_threshold=thr, split=split)
            fresh = ReducedPatchLMI(CFG).solve(s, e, e_star, time_limit_s=5.0, couple_threshold=thr, split=split)
            assert kept.status == fresh.status == "solved"
            assert np.array_equal(kept.gain.Q, fresh.gain.Q) and np.array_equal(kept.gain.R, fresh.gain.R)
    assert reused._cache and all(prob.solver is not None for prob in reused._cache.values())


def test_gain_carried_to_another_attitude_still_satisfies_the_lmis() -> None:
    # with the paper's rotation in A (our profiles leave it out: A is then the same at every attitude)
    cfg = load_teacher_config("default", overrides={"model": {"rotate": True}})
    model, sets, solver = cfg.teacher_model(), cfg.teacher_sets(), make_solver(cfg)
    rng = np.random.default_rng(11)
    e, s = margin_state(rng)
    res = solver.solve(s, e, cfg.patch.chi * e, time_limit_s=5.0)     # its first solve builds the problem
    assert res.gain is not None
    for _ in range(5):
        s2 = s.copy()
        s2[1:4] = rng.uniform(-0.4, 0.4, 3)
        g2 = res.gain.carried_to(model, s2)
        chk = check_certificate(g2, model.A(s2), model.B(s2), e, cfg.patch.chi * e, cfg.patch.tau, cfg, sets)
        assert chk.lmi_ok, chk.lambda_min
        # without carrying, a gain solved at another attitude generally is not a patch at A(s2)
    far = s.copy()
    far[1:4] = (0.5, -0.5, 2.0)
    raw = check_certificate(res.gain, model.A(far), model.B(far), e, cfg.patch.chi * e, cfg.patch.tau, cfg, sets)
    carried = check_certificate(res.gain.carried_to(model, far), model.A(far), model.B(far), e, cfg.patch.chi * e,
                                cfg.patch.tau, cfg, sets)
    assert carried.lmi_ok and raw.lambda_min["decrease"] < carried.lambda_min["decrease"]


def test_check_rejects_a_perturbed_gain() -> None:
    rng = np.random.default_rng(5)
    e, s = margin_state(rng)
    e_star = CFG.patch.chi * e
    res = SOLVER.solve(s, e, e_star)
    bad = Gain(Q=res.gain.Q, R=res.gain.R * 3.0, T=res.gain.T, s=s, tick=0, beta=res.gain.beta)
    chk = check_certificate(bad, MODEL.A(s), MODEL.B(s), e, e_star, CFG.patch.tau, CFG, SETS)
    assert not chk.certified and not chk.lmi_ok
    neg = Gain(Q=-res.gain.Q, R=res.gain.R, T=res.gain.T, s=s, tick=0, beta=1.0)
    assert not check_certificate(neg, MODEL.A(s), MODEL.B(s), e, e_star, CFG.patch.tau, CFG, SETS).certified
    nan = Gain(Q=res.gain.Q * np.nan, R=res.gain.R, T=res.gain.T, s=s, tick=0, beta=1.0)
    assert not check_certificate(nan, MODEL.A(s), MODEL.B(s), e, e_star, CFG.patch.tau, CFG, SETS).certified


def test_state_outside_the_certified_ellipsoid_is_not_certified() -> None:
    rng = np.random.default_rng(9)
    e, s = margin_state(rng, attitude=0.0, rates=0.0)
    e_star = CFG.patch.chi * e
    res = SOLVER.solve(s, e, e_star)
    big = 3.0 * e
    chk = check_certificate(res.gain, MODEL.A(s), MODEL.B(s), big, e_star, CFG.patch.tau, CFG, SETS)
    assert chk.lmi_ok and not chk.contained and not chk.certified


def test_paper_containment_form_is_stricter_than_schur() -> None:
    """Q - n diag^2(e^) > 0 implies e^' Q^-1 e^ < 1 (Cauchy-Schwarz), not conversely."""
    rng = np.random.default_rng(1)
    q = rng.normal(size=(10, 10))
    Q = q @ q.T + 0.1 * np.eye(10)
    for _ in range(200):
        x = rng.normal(size=10) * 0.3
        if np.linalg.eigvalsh(Q - 10 * np.diag(x ** 2))[0] > 0:
            assert x @ np.linalg.solve(Q, x) < 1.0
    cfgp = load_teacher_config("default", {"lmi": {"containment": "paper"}})
    blocks = lmi_blocks(Q, np.zeros((6, 10)), np.eye(6), MODEL.A(S_D), MODEL.B(S_D), np.ones(10) * 0.01, cfgp,
                        cfgp.teacher_sets())
    assert blocks["containment"].shape == (10, 10)


def test_paper_profile_certifies_nothing_in_the_band() -> None:
    cfg = load_teacher_config("paper")
    solver = make_solver(cfg)
    assert isinstance(solver, PatchLMI)
    e = np.zeros(10)
    e[0] = 0.12
    out = solve_patch(solver, cfg, S_D + e, e, cfg.patch.chi * e, cfg.patch.tau, budget_s=5.0)
    assert out.check is None or not out.check.certified


def _decoupled_miss(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A general state (every error non-zero) whose decoupled stage does not certify: the split stage's case."""
    for _ in range(200):
        e, s = margin_state(rng, attitude=0.15, rates=0.4)
        e_star = SETS.patch_centre(e, CFG.patch.chi, CFG.patch.centre == "rest")
        res = SOLVER.solve(s, e, e_star, CFG.patch.tau, time_limit_s=5.0, couple_threshold=100.0)
        if res.gain is None or res.beta >= 1.0:
            return e, s, e_star
    raise AssertionError("no state of 200 needs more than the decoupled stage")


def test_split_stage_has_no_gain_between_translation_and_attitude() -> None:
    """``split``: translation (h, vx, vy with vz) and attitude in separate blocks, so no action of one kind
    answers an error of the other kind; the coupled block of the same threshold has such terms."""
    e, s, e_star = _decoupled_miss(np.random.default_rng(3))
    trans_x, att_x = [0, 4, 5, 6], [1, 2, 3, 7, 8, 9]
    split = SOLVER.solve(s, e, e_star, CFG.patch.tau, time_limit_s=5.0, couple_threshold=0.2, split=True)
    joint = SOLVER.solve(s, e, e_star, CFG.patch.tau, time_limit_s=5.0, couple_threshold=0.2)
    assert split.gain is not None and joint.gain is not None and not split.exact
    for g, cross in ((split.gain, 0.0), (joint.gain, None)):
        f, q = g.F, g.Q
        blocks = (np.abs(f[:3][:, att_x]).max(), np.abs(f[3:][:, trans_x]).max(), np.abs(q[np.ix_(trans_x, att_x)]).max())
        if cross is None:
            assert max(blocks) > 1e-3, blocks                 # the joint block does couple them
        else:
            assert max(blocks) <= 1e-12 * max(np.abs(f).max(), 1.0), blocks
    assert split.beta >= joint.beta - 1e-6                    # a restriction: never a smaller level
    chk = check_certificate(split.gain, MODEL.A(s), MODEL.B(s), e, e_star, CFG.patch.tau, CFG, SETS)
    if chk.theorem1:
        assert independent_lmis_hold(split.gain, s, e, e_star)


def test_cascade_runs_the_split_stage_first_and_skips_blocks_already_solved() -> None:
    e, s, e_star = _decoupled_miss(np.random.default_rng(3))
    calls: list[tuple[float, bool, float]] = []

    def run(cfg) -> None:  # noqa: ANN001 - TeacherConfig
        solver = ReducedPatchLMI(cfg)
        inner = solver.solve

        def counted(*args, **kw):  # noqa: ANN002, ANN003, ANN202
            calls.append((kw["couple_threshold"], kw["split"], kw["decay"]))
            return inner(*args, **kw)

        solver.solve = counted  # type: ignore[method-assign]
        solve_patch(solver, cfg, s, e, e_star, cfg.patch.tau, budget_s=5.0)

    run(load_teacher_config("default", {"solver": {"couple_cascade": [100.0, 0.2, 0.0], "split_cascade": [0.2],
                                                   "decay_cascade": [1.0]}}))
    assert calls[0] == (100.0, False, 1.0) and calls[1] == (0.2, True, 1.0), calls
    calls.clear()
    # a second all-decoupled threshold has the same blocks as the first: it is not solved again
    run(load_teacher_config("default", {"solver": {"couple_cascade": [100.0, 50.0], "split_cascade": [],
                                                   "decay_cascade": [1.0]}}))
    assert calls == [(100.0, False, 1.0)], calls


def test_split_cascade_must_name_thresholds_of_the_couple_cascade() -> None:
    with pytest.raises(ValueError, match="split_cascade"):
        load_teacher_config("default", {"solver": {"split_cascade": [0.3]}})
