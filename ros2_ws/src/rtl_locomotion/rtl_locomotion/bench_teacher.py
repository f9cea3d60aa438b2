"""Benchmark of the teacher's LMI path against the paper reference's approach, on the same states.

* **ours**: :func:`rtl_locomotion.teacher.solve_patch`: the reduced problem (built once, Clarabel
  called directly; a fast restricted stage, the exact problem only if that does not certify), each
  gain checked at the actual ``A(s(k))`` -- the time includes the checks;
* **reference**: what the paper's implementation does: the LMIs of Theorem 1 written in cvxpy and
  the problem rebuilt at every call, no objective (a feasibility problem), solved with CVXOPT
  (Clarabel if CVXOPT is not installed). For a like-for-like feasibility question the containment
  LMI is the exact Schur form here too (the paper's literal form certifies no state, see docs).

States: the coverage sweep of S \\ L at zero attitude and with roll/pitch/yaw in +-0.2 rad, plus
states with every error component non-zero (what the robot shows), all for the default profile.
"""
from __future__ import annotations

import math
import time

import numpy as np

from rtl_locomotion.teacher import ReducedPatchLMI, solve_patch
from rtl_locomotion.teacher_coverage import S_DESIRED, sweep_states
from rtl_locomotion.teacher_model import I_YAW, STATE_DIM, TeacherConfig, load_teacher_config


def bench_states(cfg: TeacherConfig, n_grid: int = 30, n_attitude: int = 30, n_general: int = 30,
                 seed: int = 0) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """``(e, s, kind)`` samples: grid states, grid + attitude, and general states (all errors non-zero)."""
    rng = np.random.default_rng(seed)
    out: list[tuple[np.ndarray, np.ndarray, str]] = []
    for kind, pool, k in (("grid", sweep_states(cfg, 6), n_grid),
                          ("attitude", sweep_states(cfg, 6, 0.2, 1, seed), n_attitude)):
        for i in rng.choice(len(pool), size=min(k, len(pool)), replace=False):
            out.append((pool[i][0], pool[i][1], kind))
    sets = cfg.teacher_sets()
    while sum(1 for o in out if o[2] == "general") < n_general:
        e = np.zeros(STATE_DIM)
        e[0] = rng.uniform(0.7, 0.97) * sets.c[0] * rng.choice([-1, 1])
        e[4] = rng.uniform(-0.9, 0.9) * sets.c[1]
        e[1:3] = rng.uniform(-0.15, 0.15, 2)
        e[5:7] = rng.uniform(-0.08, 0.08, 2)
        e[7:10] = rng.uniform(-0.4, 0.4, 3)
        s = S_DESIRED + e
        s[I_YAW] = rng.uniform(-math.pi, math.pi)
        out.append((e, s, "general"))
    return out


def reference_solve(cfg: TeacherConfig, s: np.ndarray, e: np.ndarray, e_star: np.ndarray,
                    solver: str) -> tuple[str, float]:
    """The reference approach: build the cvxpy problem for this state and solve it (status, seconds)."""
    import cvxpy as cp

    t0 = time.perf_counter()
    model, sets, p = cfg.teacher_model(), cfg.teacher_sets(), cfg.patch
    n, m = STATE_DIM, 6
    A, B = model.A(s), model.B(s)
    Q = cp.Variable((n, n), symmetric=True)
    R = cp.Variable((m, n))
    T = cp.Variable((m, m), symmetric=True)
    e_hat = (e - e_star).reshape(n, 1)
    cb = sets.C / (sets.theta * sets.c)[:, None]
    db = sets.D / sets.d[:, None]
    a_coef = p.alpha - (1 + 1 / p.gamma) * p.kappa
    cons = [cp.bmat([[Q, R.T], [R, T]]) >> 0,
            np.eye(len(sets.c)) - cb @ Q @ cb.T >> 0,
            np.eye(len(sets.d)) - db @ T @ db.T >> 0,
            cp.bmat([[np.ones((1, 1)), e_hat.T], [e_hat, Q]]) >> 0,
            cp.bmat([[a_coef * Q, Q @ A.T + R.T @ B.T], [A @ Q + B @ R, Q / (1 + p.gamma)]]) >> 0]
    prob = cp.Problem(cp.Minimize(0), cons)
    try:
        prob.solve(solver=solver)
        status = str(prob.status)
    except cp.error.SolverError as err:
        status = f"error: {err}"
    return status, time.perf_counter() - t0


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.array(values), q)) if values else math.nan


def bench_teacher(profile: str = "default", n_grid: int = 30, n_attitude: int = 30, n_general: int = 30,
                  seed: int = 0, reference: bool = True, repeats: int = 3) -> dict[str, object]:
    """Solve-time p50/p99 of our LMI path next to the reference's, on the same states, and the ratio.

    Each state is solved ``repeats`` times by each side and its fastest time kept (as ``timeit`` does), so
    the percentiles over states measure the states, not a pause of the machine: with one solve per
    state, the p99 (the slowest of 90) moved between 29 and 103 ms from run to run on one machine.

    Returns a dict with ``ours_p50_ms``, ``ours_p99_ms``, ``ref_p50_ms``, ``ref_p99_ms``, ``ratio_p50``,
    ``ratio_p99`` (reference / ours), per-kind p50s, the certificate-check time and the agreement of
    the two on feasibility (ours: certified, i.e. all five LMIs; reference: status optimal).
    """
    import cvxpy as cp

    cfg = load_teacher_config(profile, {"lmi": {"certify": "theorem1"}})
    ours = ReducedPatchLMI(cfg)
    model, sets = cfg.teacher_model(), cfg.teacher_sets()
    ref_solver = "CVXOPT" if "CVXOPT" in cp.installed_solvers() else "CLARABEL"
    states = bench_states(cfg, n_grid, n_attitude, n_general, seed)
    ours.solve(states[0][1], states[0][0], cfg.patch.chi * states[0][0])    # warm the cache
    t_ours, t_check, t_lmi_check, t_ref = [], [], [], []
    stages: list[int] = []
    per_kind: dict[str, list[float]] = {}
    agree = feasible_ours = feasible_ref = 0
    for e, s, kind in states:
        e_star = sets.patch_centre(e, cfg.patch.chi, cfg.patch.centre == "rest")
        runs = [solve_patch(ours, cfg, s, e, e_star, cfg.patch.tau, budget_s=1.0) for _ in range(max(1, repeats))]
        out = min(runs, key=lambda o: o.elapsed_s)
        t_ours.append(out.elapsed_s)
        per_kind.setdefault(kind, []).append(out.elapsed_s)
        stages.append(out.stage)
        ok = False
        if out.check is not None:
            t_check.append(min(o.check.elapsed_s for o in runs if o.check is not None))
            t_lmi_check.append(min(o.check.lmi_elapsed_s for o in runs if o.check is not None))
            ok = out.check.theorem1
        feasible_ours += ok
        if reference:
            tries = [reference_solve(cfg, s, e, e_star, ref_solver) for _ in range(max(1, repeats))]
            status, dt = tries[0][0], min(t for _, t in tries)
            t_ref.append(dt)
            per_kind.setdefault(f"ref_{kind}", []).append(dt)
            ref_ok = status in ("optimal", "optimal_inaccurate")
            feasible_ref += ref_ok
            agree += ref_ok == ok
    ms = lambda v: 1e3 * v  # noqa: E731
    out: dict[str, object] = {
        "profile": cfg.profile, "states": len(states), "repeats": max(1, repeats), "reference_solver": ref_solver,
        "ours_p50_ms": ms(_pct(t_ours, 50)), "ours_p99_ms": ms(_pct(t_ours, 99)),
        "check_p50_us": 1e6 * _pct(t_check, 50), "check_p99_us": 1e6 * _pct(t_check, 99),
        "lmi_check_p50_us": 1e6 * _pct(t_lmi_check, 50),
        "ours_certified": feasible_ours,
        "exact_stage_fraction": float(np.mean(np.array(stages) > 0)) if stages else math.nan,
    }
    for kind, vals in per_kind.items():
        out[f"p50_ms_{kind}"] = ms(_pct(vals, 50))
    if reference:
        out.update({"ref_p50_ms": ms(_pct(t_ref, 50)), "ref_p99_ms": ms(_pct(t_ref, 99)),
                    "ratio_p50": _pct(t_ref, 50) / _pct(t_ours, 50), "ratio_p99": _pct(t_ref, 99) / _pct(t_ours, 99),
                    "ref_feasible": feasible_ref, "feasibility_agreement": agree / len(states)})
    return out


def run(report) -> None:  # noqa: ANN001 - bench/run.py's reporter
    """``make bench`` section."""
    r = bench_teacher()
    report("teacher LMI solve, ours (p50 / p99)", f"{r['ours_p50_ms']:.2f} / {r['ours_p99_ms']:.2f} ms",
           f"{r['states']} states, each the best of {r['repeats']} solves (both sides)")
    report(f"teacher LMI solve, reference cvxpy+{r['reference_solver']} rebuilt (p50 / p99)",
           f"{r['ref_p50_ms']:.1f} / {r['ref_p99_ms']:.1f} ms", "same states")
    report("teacher LMI solve, speed-up (p50 / p99)", f"{r['ratio_p50']:.1f} x / {r['ratio_p99']:.1f} x",
           "target >= 5 x")
    report("teacher certificate check (p50 / p99)", f"{r['check_p50_us']:.0f} / {r['check_p99_us']:.0f} us",
           f"LMI eigenvalues alone {r['lmi_check_p50_us']:.0f} us")


if __name__ == "__main__":
    for k, v in bench_teacher().items():
        print(f"{k:>28}: {v:.3f}" if isinstance(v, float) else f"{k:>28}: {v}")
