"""Coverage of HA-Teacher's certificate over the marginal band S \\ L (`rtl teacher coverage [profile]`).

For every state of a grid over the safety rows of S \\ L (optionally with random roll, pitch and yaw),
solve the patch for a trigger at that state (``e* = chi e``), check it at the actual ``A(s)``
(:func:`rtl_locomotion.teacher.check_certificate`) and count:

* ``certified``  -- what the profile's ``lmi.certify`` demands (the teacher's *certified* flag);
* ``theorem1``   -- all five LMIs of Theorem 1 hold at the state;
* ``nominal``    -- and Definition 2 (i)-(iii) holds on the nominal model over ``tau`` steps;
* ``robust``     -- and it holds for every mismatch of Assumption 1 (``lmi.mismatch``).

Failing states are grouped into regions (bins of the rows and the attitude). The report also gives
solve and check times and the self-learning price: ``tau`` and the nominal number of steps until the
state is back in L (what an early hand-back could give back).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from rtl_locomotion.teacher import make_solver, solve_patch
from rtl_locomotion.teacher_model import (I_H, I_PITCH, I_ROLL, I_YAW, STATE_DIM, TeacherConfig, best_epsilon,
                                          load_teacher_config)

#: desired state used to place the sweep (h = 0.30 m, vx = 0.4 m/s; REFERENCE §1)
S_DESIRED = np.array([0.30, 0, 0, 0, 0.4, 0, 0, 0, 0, 0], dtype=float)


@dataclass
class CoverageReport:
    """Fractions (0..1) of the swept states of S \\ L, with the failing regions."""

    profile: str
    attitude: float
    n: int
    certified: float
    theorem1: float
    nominal: float
    robust: float
    tau: int
    tau_min: float
    tau_min_best: float
    solve_p50_ms: float              # the cascade with its checks (what a trigger costs)
    solve_p99_ms: float
    check_p50_us: float
    return_steps_median: float          # nominal steps until e is back in L (certified states)
    certify: str
    failing: list[dict] = field(default_factory=list)
    regions: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def sweep_states(cfg: TeacherConfig, grid: int = 12, attitude: float = 0.0, samples: int = 1,
                 seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """States ``(e, s)`` on a ``(2 grid)^p`` grid of cell centres over ``-c <= C e <= c`` (rows that
    pick one state component), keeping those outside L; each with ``samples`` random attitudes in
    ``+-attitude`` rad (roll and pitch enter e, yaw only A(s)); other errors zero."""
    sets = cfg.teacher_sets()
    rng = np.random.default_rng(seed)
    idx = []
    for row in sets.C:
        nz = np.flatnonzero(np.abs(row) > 0)
        if len(nz) != 1:
            raise ValueError("the sweep needs safety rows that each pick one state component")
        idx.append(int(nz[0]))
    frac = -1.0 + (2.0 * np.arange(2 * grid) + 1.0) / (2 * grid)       # cell centres of [-1, 1]
    mesh = np.stack(np.meshgrid(*[frac] * len(idx), indexing="ij"), axis=-1).reshape(-1, len(idx))
    out = []
    for f in mesh:
        if np.all(np.abs(f) <= sets.eta):
            continue
        for _ in range(max(samples, 1) if attitude > 0 else 1):
            e = np.zeros(STATE_DIM)
            for k, (i, row) in enumerate(zip(idx, sets.C)):
                e[i] = f[k] * sets.c[k] / row[i]
            s = S_DESIRED.copy()
            if attitude > 0:
                roll, pitch, yaw = rng.uniform(-attitude, attitude, 3)
                e[I_ROLL], e[I_PITCH] = roll, pitch
                s[I_YAW] = yaw
            s = s + e
            s[I_YAW] = s[I_YAW]          # e_yaw = 0: yaw lives in s only
            out.append((e, s))
    return out


def _return_steps(gain, A, B, e, e_star, sets, limit: int) -> int:  # noqa: ANN001
    """Nominal steps until e is back in L under the patch gain (limit if never)."""
    acl = A + B @ gain.F
    x = e - e_star
    for j in range(1, limit + 1):
        x = acl @ x
        if sets.in_L(e_star + x):
            return j
    return limit


def _regions(failing: list[dict], cfg: TeacherConfig) -> list[str]:
    """Failing states grouped by the band they sit in (per safety row) and by |attitude|."""
    if not failing:
        return []
    sets = cfg.teacher_sets()
    groups: dict[tuple, list[dict]] = {}
    for f in failing:
        key = tuple("edge" if r > 0.9 else "band" if r > sets.eta else "inside L" for r in f["rows"])
        key += ("|att|>0.1" if f["att"] > 0.1 else "|att|<=0.1",)
        groups.setdefault(key, []).append(f)
    out = []
    for key, items in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        rows = np.array([it["rows"] for it in items])
        desc = ", ".join(f"row {i}: |Ce|/c in [{rows[:, i].min():.2f}, {rows[:, i].max():.2f}]"
                         for i in range(rows.shape[1]))
        reasons = Counter(it["why"] for it in items)
        betas = np.array([it["beta"] for it in items if math.isfinite(it["beta"])])
        brange = f"; beta in [{betas.min():.3g}, {betas.max():.3g}]" if betas.size else ""
        why = ", ".join(f"{k} x{v}" for k, v in reasons.most_common())
        out.append(f"{len(items)} states ({'/'.join(key)}): {desc}{brange}; fails: {why}")
    return out


def coverage(cfg: TeacherConfig, states: list[tuple[np.ndarray, np.ndarray]], attitude: float = 0.0,
             progress: bool = False) -> CoverageReport:
    """Solve and check a patch at each state (see the module docstring); ``progress``: a bar on stderr."""
    t_start = time.perf_counter()
    solver = make_solver(cfg)
    model, sets = cfg.teacher_model(), cfg.teacher_sets()
    tau = cfg.patch.tau
    counts = np.zeros(4)
    solve_t, check_t, ret = [], [], []
    failing: list[dict] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(states), unit="state", file=sys.stderr, dynamic_ncols=True, leave=False,
                   desc=f"coverage {'+-%g rad' % attitude if attitude > 0 else 'zero attitude'}")
    for e, s in states:
        if bar is not None:
            bar.update(1)
        e_star = sets.patch_centre(e, cfg.patch.chi, cfg.patch.centre == "rest")
        out = solve_patch(solver, cfg, s, e, e_star, tau, budget_s=max(cfg.solver.time_limit_s, 2.0))
        res, chk = out.result, out.check
        solve_t.append(out.elapsed_s)
        why = res.status
        flags = (False, False, False, False)
        if res.gain is not None and chk is not None:
            A, B = model.A(s), model.B(s)
            check_t.append(chk.elapsed_s)
            flags = (chk.certified, chk.theorem1, chk.theorem1 and chk.nominal_ok, chk.theorem1 and chk.robust_ok)
            if chk.certified:
                ret.append(_return_steps(res.gain, A, B, e, e_star, sets, 4 * tau))
            why = "" if chk.certified else ("unverified: " + "+".join(chk.failed()) if not chk.lmi_ok
                                             else "containment" if not chk.contained
                                             else "+".join(chk.failed()) or "definition2")
        counts += np.array(flags, dtype=float)
        if not flags[0]:
            failing.append({"e": [round(float(v), 4) for v in e], "yaw": round(float(s[I_YAW]), 3),
                            "rows": [round(float(r), 3) for r in sets.rows(e)],
                            "att": float(np.max(np.abs([e[I_ROLL], e[I_PITCH], s[I_YAW]]))),
                            "beta": round(float(res.beta), 4), "why": why})
    if bar is not None:
        bar.close()
    n = max(len(states), 1)
    eps_best, t_best = best_epsilon(cfg.patch.chi, cfg.patch.alpha)
    st = np.array(solve_t) * 1e3 if solve_t else np.zeros(1)
    rep = CoverageReport(
        profile=cfg.profile, attitude=attitude, n=len(states), certified=counts[0] / n, theorem1=counts[1] / n,
        nominal=counts[2] / n, robust=counts[3] / n, tau=tau, tau_min=cfg.tau_min(), tau_min_best=t_best,
        solve_p50_ms=float(np.percentile(st, 50)), solve_p99_ms=float(np.percentile(st, 99)),
        check_p50_us=float(np.median(check_t) * 1e6) if check_t else math.nan,
        return_steps_median=float(np.median(ret)) if ret else math.nan, certify=cfg.lmi.certify,
        failing=failing, regions=_regions(failing, cfg))
    rep.wall_s = time.perf_counter() - t_start
    return rep


def run_profile(profile: str, grid: int, attitude: float, samples: int, seed: int,
                progress: bool = False) -> list[CoverageReport]:
    """Coverage at zero attitude and (if ``attitude`` > 0) over random attitudes in +-attitude."""
    cfg = load_teacher_config(profile)
    reports = [coverage(cfg, sweep_states(cfg, grid), 0.0, progress)]
    if attitude > 0:
        reports.append(coverage(cfg, sweep_states(cfg, grid, attitude, samples, seed), attitude, progress))
    return reports


def format_report(rep: CoverageReport, max_regions: int = 6) -> str:
    pct = lambda v: f"{100.0 * v:5.1f} %"  # noqa: E731
    att = "zero attitude" if rep.attitude == 0 else f"roll/pitch/yaw in +-{rep.attitude:g} rad"
    lines = [f"  {att}: {rep.n} states of S \\ L",
             f"    certified ({rep.certify}): {pct(rep.certified)}   theorem1: {pct(rep.theorem1)}   "
             f"nominal Def. 2: {pct(rep.nominal)}   robust Def. 2: {pct(rep.robust)}",
             f"    solve p50 {rep.solve_p50_ms:.2f} ms, p99 {rep.solve_p99_ms:.2f} ms; "
             f"check p50 {rep.check_p50_us:.0f} us;"
             f" nominal return to L: median {rep.return_steps_median:g} steps (tau {rep.tau})"]
    if rep.regions:
        lines.append("    failing regions:")
        lines += [f"      {r}" for r in rep.regions[:max_regions]]
        if len(rep.regions) > max_regions:
            lines.append(f"      ... {len(rep.regions) - max_regions} more")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """CLI: ``rtl teacher coverage [profile ...]`` (default: the default profile next to the paper's)."""
    ap = argparse.ArgumentParser(prog="rtl teacher coverage", description=__doc__.splitlines()[0])
    ap.add_argument("profiles", nargs="*", default=["default", "paper"], help="profile names or YAML paths")
    ap.add_argument("--grid", type=int, default=12,
                    help="cells per half-row: a grid of (2 grid)^p points for p safety rows (the 4-row "
                         "'wild' profile at 12: 331,776 points, hours; use 3: about a minute)")
    ap.add_argument("--attitude", type=float, default=0.2, help="random roll/pitch/yaw range, rad (0: none)")
    ap.add_argument("--samples", type=int, default=4, help="attitude samples per grid point")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None, help="write the reports (with failing states) here")
    args = ap.parse_args(argv)
    all_reports = []
    for prof in args.profiles:
        try:
            cfg = load_teacher_config(prof)
        except (ValueError, OSError) as err:
            print(f"rtl teacher coverage: {err}", file=sys.stderr)
            return 2
        print(f"profile '{cfg.profile}' ({prof}): chi {cfg.patch.chi}, theta {cfg.patch.theta}, alpha "
              f"{cfg.patch.alpha}, kappa {cfg.patch.kappa}, gamma {cfg.patch.gamma}, T {cfg.model.period} s, "
              f"{cfg.model.discretization}, containment {cfg.lmi.containment}; tau {cfg.patch.tau} "
              f"(tau_min {cfg.tau_min():.2f} at eps {cfg.patch.epsilon:g})", flush=True)
        reps = run_profile(prof, args.grid, args.attitude, args.samples, args.seed, progress=sys.stderr.isatty())
        for rep in reps:
            print(format_report(rep), flush=True)
        all_reports += reps
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in all_reports], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
