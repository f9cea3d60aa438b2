"""The fallback chain: infeasible, timed-out and unverifiable solves; never an exception in the control path."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_locomotion.teacher import Gain, SolveResult, Teacher, make_solver, solve_patch
from rtl_locomotion.teacher_model import best_epsilon, load_teacher_config

S_D = np.array([0.30, 0, 0, 0, 0.4, 0, 0, 0, 0, 0.0])


def e_h(h: float, vx: float = 0.0) -> np.ndarray:
    e = np.zeros(10)
    e[0], e[4] = h, vx
    return e


def run_to_trigger(t: Teacher, e_trigger: np.ndarray, start: int = 0):  # noqa: ANN201
    t.step(e_h(0.05), S_D + e_h(0.05), start)
    return t.step(e_trigger, S_D + e_trigger, start + 1)


def test_infeasible_by_parameters_takes_the_fallback_path() -> None:
    """alpha - (1 + 1/gamma) kappa < 0: LMI 5 has no solution anywhere."""
    eps, tmin = best_epsilon(0.65, 0.8)
    cfg = load_teacher_config("default", {"patch": {"alpha": 0.8, "kappa": 0.5, "gamma": 1.0, "epsilon": eps,
                                                    "tau": math.ceil(tmin)}, "worker": {"mode": "inline"}})
    with Teacher(cfg) as t:
        assert t.default_gain is None and "no default gain" in t.startup_warning
        a = run_to_trigger(t, e_h(0.12))
        assert a.patch_active and not a.certified and a.level == "standstill"
        assert t.sets.in_A(a.action) and np.all(np.isfinite(a.action))
        for k in range(2, 10):                      # keeps acting, never raises
            a = t.step(e_h(0.12), S_D + e_h(0.12), k)
            assert not a.certified and np.all(np.isfinite(a.action))
        c = t.counters
        assert c["triggers"] == 1 and c["level_standstill"] == 1 and c["uncertified_patches"] == 1
        assert c["trigger_solve_infeasible"] + c["trigger_solve_numerical"] == 1
        assert c["uncertified_ticks"] == 9 and c.get("exception", 0) == 0


def test_infeasible_state_far_outside_S_does_not_raise() -> None:
    cfg = load_teacher_config("default", {"worker": {"mode": "inline"}})
    with Teacher(cfg) as t:
        a = run_to_trigger(t, e_h(0.6, 2.0))
        assert a.patch_active and not a.certified and t.sets.in_A(a.action)
        assert t.counters["uncertified_patches"] == 1


class BrokenSolver:
    """Stands in for the solver: every solve fails the given way."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.calls = 0

    def solve(self, s, e, e_star, tau_rem=None, tick=0, time_limit_s=None, **kw):  # noqa: ANN001, ANN003, ANN201
        self.calls += 1
        if self.kind == "garbage":            # solved, but the gain does not pass the check: unverifiable
            g = Gain(Q=-np.eye(10), R=np.ones((6, 10)), T=np.eye(6), s=np.asarray(s), tick=tick, beta=0.5)
            return SolveResult("solved", g, 0.5, 1e-4, 1e-4)
        return SolveResult(self.kind, None, math.inf, 1e-4, 1e-4)


@pytest.mark.parametrize("kind", ["infeasible", "timeout", "numerical", "error", "garbage"])
def test_failed_solve_falls_back_to_last_verified_then_default_then_standstill(kind: str) -> None:
    cfg = load_teacher_config("default", {"worker": {"mode": "off"}})
    with Teacher(cfg) as t:
        first = run_to_trigger(t, e_h(0.12))                       # a working solve: certified
        assert first.certified and first.level == "solve" and t.last_verified is not None
        for k in range(2, 2 + cfg.patch.tau):
            t.step(e_h(0.05), S_D + e_h(0.05), k)                  # window ends, back in L
        t._solver = BrokenSolver(kind)                             # noqa: SLF001 - break the solver
        before = t.counters.copy()
        k0 = 2 + cfg.patch.tau
        a = run_to_trigger(t, e_h(0.121), k0)                      # nearby: the last verified gain certifies
        assert a.certified and a.level == "last_verified"
        key = f"trigger_solve_{'solved' if kind == 'garbage' else kind}"
        assert t.counters[key] - before[key] == 1
        if kind == "garbage":
            assert t.counters["trigger_solve_unverified"] == 1
        # far from that patch's state: the last verified gain no longer certifies; the default may
        for k in range(k0 + 2, k0 + 2 + cfg.patch.tau):
            t.step(e_h(0.05), S_D + e_h(0.05), k)
        k1 = k0 + 2 + cfg.patch.tau
        a = run_to_trigger(t, e_h(-0.14, 0.3), k1)
        assert a.level in ("default", "last_verified") or a.level.startswith("best_uncertified")
        assert a.certified == (not a.level.startswith("best_uncertified"))
        # no verified gain at all: stand-still
        t.last_verified = None
        t.default_gain = None
        for k in range(k1 + 2, k1 + 2 + cfg.patch.tau):
            t.step(e_h(0.05), S_D + e_h(0.05), k)
        a = run_to_trigger(t, e_h(0.13), k1 + 2 + cfg.patch.tau)
        assert a.level == "standstill" and not a.certified and t.sets.in_A(a.action)
        assert a.action[2] < 0.0                                  # pushes h back down
        c = t.counters
        assert c["level_last_verified"] >= 1 and c["level_standstill"] == 1 and c.get("exception", 0) == 0


def test_invalid_inputs_and_internal_errors_never_raise() -> None:
    cfg = load_teacher_config("default", {"worker": {"mode": "off"}})
    with Teacher(cfg) as t:
        a = t.step(np.full(10, np.nan), S_D, 0)
        assert a.level == "standstill" and np.all(np.isfinite(a.action)) and t.counters["invalid_state"] == 1
        a = t.step(np.zeros(3), S_D, 1)
        assert a.level == "standstill"

        def boom(*args, **kw):  # noqa: ANN002, ANN003, ANN202
            raise RuntimeError("injected")

        t.on_trigger = boom                                        # type: ignore[method-assign]
        a = run_to_trigger(t, e_h(0.12), 2)
        assert a.level == "standstill" and "exception" in a.reason and t.counters["exception"] == 1
        assert np.all(np.isfinite(a.action)) and t.sets.in_A(a.action)
    # the solve cascade itself, on input of the wrong shape or non-finite: an outcome, no exception
    solver = make_solver(cfg)
    for e, s in ((np.zeros(3), S_D), (np.full(10, np.inf), S_D), (np.zeros(10), np.zeros(4))):
        out = solve_patch(solver, cfg, s, e, np.zeros(10), cfg.patch.tau, budget_s=1.0)
        assert out.result.gain is None and out.result.status == "error"


def test_deferred_standby_is_the_standby_of_the_same_tick() -> None:
    """Teacher.step(defer_standby=True) (the fast loop): with no patch active it returns a function that
    gives exactly the candidate the plain step gives, even when called after the solve-ahead worker
    was fed (the fast loop calls it from the coordinator, after the step); a patch tick returns the
    action itself."""
    cfg = load_teacher_config("default", {"worker": {"mode": "inline", "ahead": True}})
    plain, lazy = Teacher(cfg), Teacher(cfg)
    errs = [e_h(0.02), e_h(0.05, 0.1), e_h(0.12), e_h(0.1, 0.2)] + [e_h(0.03)] * (cfg.patch.tau + 3)
    kinds, levels = set(), set()
    for k, e in enumerate(errs):
        a = plain.step(e, S_D + e, k)
        b = lazy.step(e, S_D + e, k, defer_standby=True)
        kinds.add(callable(b))
        if callable(b):
            assert not a.patch_active
            b = b()
            levels.add(b.level)
        assert np.array_equal(a.action, b.action) and (a.level, a.certified, a.patch_active) == \
            (b.level, b.certified, b.patch_active)
    assert kinds == {True, False}           # both standby and patch ticks were seen
    assert "presolved" in levels            # ... and standby ticks that use the worker's gain


def _check(worst_row: float, level: float, tick: int):  # noqa: ANN202
    from rtl_locomotion.teacher import CertificateCheck

    chk = CertificateCheck(lmi_ok=True, contained=False, nominal_ok=True, robust_ok=True, certified=False,
                           lambda_min={}, level=level, elapsed_s=0.0, worst_row=worst_row)
    chk.gain = Gain(Q=np.eye(10), R=np.zeros((6, 10)), T=np.eye(6), s=S_D, tick=tick,  # type: ignore[attr-defined]
                     beta=1.0)
    return chk


def test_uncertified_gains_that_rank_the_same_act_with_the_freshest() -> None:
    """Stress runs on the wild course (session 23): every late first action was an older verified gain whose
    check at the trigger state equalled the trigger solve's to 1e-4 in the level and 1e-8 in the trajectory
    (the same channel solution). Within the tolerance the trigger's own solve (age 0) acts; outside it the
    better rank still wins, whatever its age."""
    from rtl_locomotion.teacher import freshest_of_best

    solve, old, default = ("solve", _check(0.7256, 1.06402, 100)), ("last_verified", _check(0.7256, 1.06394, 42)), \
        ("default", _check(0.7203, 1.6848, -1))
    assert freshest_of_best([solve, old, default], 0.01)[0] == "solve"
    assert freshest_of_best([old, default, solve], 0.01)[0] == "solve"          # order does not matter
    assert freshest_of_best([solve, old, default], 0.0)[0] == "last_verified"  # no tolerance: the strict rank
    better = ("last_verified", _check(0.7256, 0.9, 42))                       # clearly deeper in its ellipsoid
    assert freshest_of_best([solve, better, default], 0.01)[0] == "last_verified"
    leaves = ("solve", _check(1.2, 0.5, 100))                                 # its trajectory leaves S
    assert freshest_of_best([leaves, old], 0.01)[0] == "last_verified"
    assert freshest_of_best([("solve", _check(1.005, 1.0, 100)), ("old", _check(1.0, 1.0, 3))], 0.01)[0] == "solve"
