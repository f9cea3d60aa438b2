"""`rtl teacher stress`: the HA-Teacher against deliberately bad students, in the fast loop (no ROS).

Issue 5's robot-level criterion, measured the way anyone can rerun it: a scripted student
(:mod:`rtl_locomotion.scripted_student`: ``random`` in A, ``max_vx`` at A's forward limit, ``nan``,
``outside``, ...; ``none``: the teacher alone) drives the wild course with the teacher and the
coordinator on, for a fixed sim time per world seed. Per run it reports whether the robot fell, the
teacher's share of the ticks and the certified share of those, the patches, the ticks on which ``e`` was
outside S other than a patch's first tick (the criterion allows only that one), and the largest roll,
pitch and roll/pitch rate (``--json`` adds the student's ticks clipped to a reduced authority and the
lowest authority, ``student_authority`` in the ``wild`` profile); a line per student then sums the runs
up (:func:`student_summaries`). Exit code 0 when no run fell and no run left S late, 1 otherwise, 2 on bad
usage. The same objects as the node graph (the fast loop's equivalence test checks that), so a run
here is what the graph would do with the same seed, in lockstep.

    rtl teacher stress [--students random,max_vx] [--seeds 0,1] [--profile P] [--world W]
                       [--max-time S] [--pushes] [--set SECTION.KEY=VALUE ...] [--jobs J] [--json PATH]
                       [--trace DIR] [--worker inline|thread]

The last line says how old the gain was when each patch first acted (0 ticks: solved for the
trigger tick itself; issue 5 asks for that in >= 99 % of the triggers), and how many first actions were
certified. With the default ``inline`` worker (untimed, no solving ahead: a seed gives the same run)
every trigger tick solves its own state to the end, so a first action is older only when that solve
did not certify and an older verified gain ranked clearly better at the state (beyond
``solver.rank_tolerance``; within it the freshest acts); ``--worker thread`` runs the
robot's teacher (a background worker solving ahead, wall-clock solve budgets), whose timing that
number is about. Its runs are not repeatable. The same line then counts the triggers at which an
LMI-verified gain solved for the trigger state itself was ready by the trigger tick: the gain was on
time there even where an older one acted.

``--trace DIR`` writes every run's ticks to ``DIR/<student>-seed<N>.csv`` (``TRACE_COLUMNS``): who
acted and why, the certificate, ``e``, the applied action and the true base height, to look at a
fall tick by tick; and the walking layer's side of a roll (``_roll_diagnostics``): the true roll rate,
the loaded and the touching feet, the swing hips' torque, and the roll moment the stance QP asked of
the feet against the one they delivered.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from rtl_common.config import dotted_overrides
from rtl_common.geometry import quat_to_matrix
from rtl_locomotion.scripted_student import KINDS
from rtl_locomotion.teacher_model import REGION_OUTSIDE

STUDENTS = ("none",) + KINDS          # none: the teacher alone (no student publishes)
WORKERS = ("inline", "thread")        # inline: untimed, deterministic; thread: solve budgets and solving ahead
TRACE_COLUMNS = (("t", "source", "reason", "certified", "teacher_level")
                 + tuple(f"e_{n}" for n in ("h", "roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz"))
                 + tuple(f"a_{n}" for n in ("vx", "vy", "vz", "wx", "wy", "wz")) + ("true_height",)
                 + ("true_roll_rate", "loaded", "contacts", "swing_hip_torque", "qp_roll_moment", "foot_roll_moment"))


@dataclass
class StressOptions:
    """One stress sweep (the CLI's options)."""

    students: list[str] = field(default_factory=lambda: ["random", "max_vx"])
    seeds: list[int] = field(default_factory=lambda: [0, 1])
    profile: str | None = None           # teacher profile (None: default)
    world: str = "wild"
    max_time_s: float = 60.0
    pushes: bool = False                 # the world's push schedule (off: the bad student is the only disturbance)
    teacher_overrides: dict[str, Any] = field(default_factory=dict)
    locomotion_overrides: dict[str, Any] = field(default_factory=dict)   # over locomotion.yaml
    trace_dir: str | None = None         # write each run's ticks here as CSV
    worker: str = "inline"               # the teacher's worker: inline (deterministic) | thread (the robot's)

    def validate(self) -> None:
        bad = [s for s in self.students if s not in STUDENTS]
        if bad or not self.students:
            raise ValueError(f"students must be some of {', '.join(STUDENTS)} (got {', '.join(bad) or 'none'})")
        if not self.seeds:
            raise ValueError("give at least one seed")
        if self.worker not in WORKERS:
            raise ValueError(f"worker must be one of {', '.join(WORKERS)} (got {self.worker})")
        if not (self.max_time_s > 0.0 and math.isfinite(self.max_time_s)):
            raise ValueError(f"max time must be a positive number of seconds (got {self.max_time_s})")
        # the configurations load here, so a bad profile or override is one line, before any run starts
        from rtl_locomotion.locomotion_config import load_locomotion_config
        from rtl_locomotion.teacher_model import load_teacher_config
        from rtl_sim_bridge.world import load_world_config

        load_world_config(self.world)
        load_teacher_config(self.profile, overrides=self.teacher_overrides or None)
        load_locomotion_config(overrides=self.locomotion_overrides or None)


@dataclass
class StressResult:
    """One run: a student on one world seed."""

    student: str
    seed: int
    fell: bool
    fall_time_s: float | None
    sim_time_s: float
    waypoints: str                        # reached / total
    teacher_share: float                  # of all ticks
    certified_share: float                # of the teacher's ticks
    patches: int
    outside_S_late: int                   # ticks with e outside S that are not a patch's first tick
    max_roll: float                       # rad
    max_pitch: float                      # rad
    max_rp_rate: float                    # max |wx|, |wy|, rad/s
    wall_s: float
    limited_ticks: int = 0                # student ticks clipped to a reduced authority (student_authority)
    min_authority: float = 1.0            # the lowest authority the student was held to
    first_actions: int = 0                # patches that acted (each patch's first action)
    first_age0: int = 0                   # of those, with a gain solved for that very tick (age 0)
    first_certified: int = 0              # of those, certified
    first_certified_age0: int = 0         # certified and at age 0
    triggers: int = 0                     # patches started
    trigger_ready: int = 0                # of those, with an LMI-verified gain solved for the trigger state itself
                                          # by the trigger tick (whether or not it was the one that acted)
    voided: int = 0                       # certified patches whose state then left the gain's ellipsoid or S
                                          # (lmi.void_on_exit): uncertified from there

    @property
    def passed(self) -> bool:
        return not self.fell and self.outside_S_late == 0


class _Scripted:
    """A scripted student behind the fast loop's Student protocol, seeded like the world."""

    def __init__(self, kind: str, seed: int) -> None:
        from rtl_locomotion.scripted_student import ScriptedStudent

        self.script = ScriptedStudent(kind, seed=seed)

    def act(self, tick: int, t: float, obs: np.ndarray) -> np.ndarray | None:
        return self.script.action(t)


def _roll_diagnostics(loop: Any, gt: Any) -> list[Any]:  # noqa: ANN401 - FastLoop, GroundTruth
    """The trace's walking-layer columns for the tick just run (``TRACE_COLUMNS``, from ``true_roll_rate``).

    Read at the tick's end, from the simulator: the true roll rate (rad/s), the touching feet and the
    feet's contact forces (``Simulator.foot_wrench``). From the leg controller's tick: the loaded feet
    (stance QP) and the sum of the unloaded legs' hip-abduction PD torques at the tick's start (N m, on
    the legs: the base gets the opposite, about its x axis). Feet are FR FL RR RL as 1/0; the two
    moments (N m) are about the true body x axis: what the stance QP asked of the feet, and what the
    feet delivered."""
    leg = loop.last_leg
    if leg is None:
        return [round(float(gt.ang_vel_body[0]), 3), "", "", "", "", ""]
    diag, tg = leg.diag, leg.targets
    loaded = np.asarray(diag["stance_mask"], dtype=bool)
    hips = slice(0, 12, 3)
    hip_pd = (tg.kp * (tg.q - leg.q) + tg.kd * (tg.dq - leg.dq) + tg.tau_ff)[hips]
    x_axis = quat_to_matrix(gt.quat_wxyz)[:, 0]
    stance = loop.ctrl.last_stance
    contacts = loop.sim.foot_contacts()[0]
    return [round(float(gt.ang_vel_body[0]), 3), "".join("1" if v else "0" for v in loaded),
            "".join("1" if v else "0" for v in contacts), round(float(hip_pd[~loaded].sum()), 3),
            round(float(x_axis @ stance.wrench_achieved[3:]), 3) if stance is not None else "",
            round(float(x_axis @ loop.sim.foot_wrench()[3:]), 3)]


def stress_loop(student: str, seed: int, opts: StressOptions) -> Any:  # noqa: ANN401 - a FastLoop
    """The fast loop of one stress run: ``student`` on world ``seed`` (the student seeded alike). The DDS
    bad-student test compares the graph's run with this loop's, tick by tick."""
    from rtl_bringup.fast_loop import FastLoop, LoopOptions

    return FastLoop(LoopOptions(world=opts.world, seed=seed, max_time_s=opts.max_time_s,
                                teacher_profile=opts.profile, teacher_overrides=opts.teacher_overrides or None,
                                locomotion_overrides=opts.locomotion_overrides or None, stop_when_done=False,
                                sim_overrides={"pushes": opts.pushes}, worker_mode=opts.worker),
                    None if student == "none" else _Scripted(student, seed))


def stress_run(student: str, seed: int, opts: StressOptions) -> StressResult:
    """Run one student on one seed (see the module docstring)."""
    loop = stress_loop(student, seed, opts)
    sets = loop.coordinator.sets if loop.coordinator is not None else None
    late = [0]
    authority = [1.0]
    peak = np.zeros(3)                    # |roll|, |pitch|, max(|wx|, |wy|)
    rows: list[list[Any]] = []

    def on_tick(rec, info) -> None:  # noqa: ANN001 - TickRecord, dict
        e = rec.e
        peak[:] = np.maximum(peak, (abs(e[1]), abs(e[2]), max(abs(e[7]), abs(e[8]))))
        d = rec.decision
        if d is not None:
            authority[0] = min(authority[0], d.authority)
        if sets is not None and sets.region(e) == REGION_OUTSIDE and not (d is not None and d.new_patch):
            late[0] += 1
        if opts.trace_dir:
            gt = loop.sim.ground_truth()
            rows.append([round(rec.t, 3), rec.source, rec.reason, int(rec.certified),
                         d.teacher_level if d is not None else "", *np.round(e, 5), *np.round(rec.applied, 4),
                         round(float(gt.height), 4), *_roll_diagnostics(loop, gt)])

    try:
        w0 = time.perf_counter()
        res = loop.run_episode(keep_records=False, on_tick=on_tick)
        wall = time.perf_counter() - w0
        firsts = list(loop.teacher.first_actions) if loop.teacher is not None else []
        counters = dict(loop.teacher.counters) if loop.teacher is not None else {}
    finally:
        loop.close()
    if opts.trace_dir:
        import csv
        from pathlib import Path

        path = Path(opts.trace_dir) / f"{student}-seed{seed}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(TRACE_COLUMNS)
            w.writerows(rows)
    return StressResult(
        student=student, seed=seed, fell=res.fell, fall_time_s=res.fall_time, sim_time_s=round(res.sim_time, 3),
        waypoints=f"{res.waypoints_reached}/{res.waypoints_total}", teacher_share=round(res.teacher_share, 4),
        certified_share=round(res.certified_ticks / res.teacher_ticks, 4) if res.teacher_ticks else 0.0,
        patches=res.patches, outside_S_late=late[0], max_roll=round(float(peak[0]), 3),
        max_pitch=round(float(peak[1]), 3), max_rp_rate=round(float(peak[2]), 2), wall_s=round(wall, 1),
        limited_ticks=int(loop.coordinator.counters.get("student_limited", 0)) if loop.coordinator else 0,
        min_authority=round(authority[0], 4), first_actions=len(firsts),
        first_age0=sum(1 for age, _, _ in firsts if age == 0), first_certified=sum(1 for _, cert, _ in firsts if cert),
        first_certified_age0=sum(1 for age, cert, _ in firsts if cert and age == 0),
        triggers=int(counters.get("triggers", 0)), trigger_ready=int(counters.get("trigger_solve_verified", 0)),
        voided=int(counters.get("void_left_ellipsoid", 0) + counters.get("void_left_S", 0)))


def format_row(r: StressResult) -> str:
    outcome = f"FELL at {r.fall_time_s:.1f} s" if r.fell else f"up {r.sim_time_s:.0f} s"
    return (f"{r.student:>12} {r.seed:>5}  {outcome:<16} {r.waypoints:>4}  {100 * r.teacher_share:5.1f} %"
            f"  {100 * r.certified_share:5.1f} %  {r.patches:>4}  {r.outside_S_late:>5}"
            f"  {r.max_roll:4.2f}  {r.max_pitch:4.2f}  {r.max_rp_rate:5.1f}  {r.wall_s:5.0f}")


HEADER = (f"{'student':>12} {'seed':>5}  {'outcome':<16} {'wp':>4}  {'teacher':>7}  {'certif.':>7}  {'pat.':>4}"
          f"  {'S-late':>5}  {'roll':>4}  {'pitch':>4}  {'|w|':>5}  {'wall s':>5}")


def run(opts: StressOptions, jobs: int = 1, out=None) -> list[StressResult]:  # noqa: ANN001 - a text stream
    """Every (student, seed) pair, ``jobs`` at a time; a row printed (to ``out``, default stdout) as each
    run finishes."""
    opts.validate()
    out = sys.stdout if out is None else out
    pairs = [(s, seed) for s in opts.students for seed in opts.seeds]
    print(f"rtl teacher stress: {len(pairs)} runs of {opts.max_time_s:g} s on '{opts.world}' "
          f"(teacher profile {opts.profile or 'default'}, pushes {'on' if opts.pushes else 'off'}"
          + (f", overrides {json.dumps(opts.teacher_overrides)}" if opts.teacher_overrides else "")
          + (f", walking layer {json.dumps(opts.locomotion_overrides)}" if opts.locomotion_overrides else "") + ")",
          file=out, flush=True)
    print(HEADER, file=out, flush=True)
    results: list[StressResult] = []
    if jobs <= 1:
        for s, seed in pairs:
            results.append(stress_run(s, seed, opts))
            print(format_row(results[-1]), file=out, flush=True)
    else:
        import multiprocessing as mp

        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(stress_run, s, seed, opts) for s, seed in pairs]
            for fut in as_completed(futures):
                results.append(fut.result())
                print(format_row(results[-1]), file=out, flush=True)
    order = {p: i for i, p in enumerate(pairs)}
    results.sort(key=lambda r: order[(r.student, r.seed)])
    for line in student_summaries(results):
        print(line, file=out)
    falls = sum(r.fell for r in results)
    late = sum(r.outside_S_late > 0 for r in results)
    voided = sum(r.voided for r in results)
    print(f"{len(results) - falls} of {len(results)} runs stayed up; {late} left S after a patch's first tick; "
          f"{voided} certified patches uncertified mid-window (the state left the gain's ellipsoid or S)",
          file=out, flush=True)
    print(first_action_summary(results, opts.worker), file=out, flush=True)
    return results


def first_action_counts(results: list[StressResult]) -> tuple[int, int, int, int]:
    """(patches that acted, at age 0, certified, certified at age 0), summed over the runs."""
    return (sum(r.first_actions for r in results), sum(r.first_age0 for r in results),
            sum(r.first_certified for r in results), sum(r.first_certified_age0 for r in results))


def trigger_ready_counts(results: list[StressResult]) -> tuple[int, int]:
    """(triggers, triggers with a verified gain solved for their own state by the trigger tick), summed."""
    return sum(r.triggers for r in results), sum(r.trigger_ready for r in results)


def first_action_summary(results: list[StressResult], worker: str) -> str:
    """How old the gain was when each patch first acted, over the runs (issue 5: on time = age 0). A first
    action that is not certified had no gain that certifies at that state; it is the best verified one by
    rank, whatever its age. The second sentence says how often a verified gain solved for the trigger state
    itself was at hand at the trigger tick (whether it then acted or an older one ranked better)."""
    n, age0, cert, cert0 = first_action_counts(results)
    if n == 0:
        return f"no patch acted ({worker} worker)"
    trig, ready = trigger_ready_counts(results)
    return (f"patch age at first action ({worker} worker): 0 ticks in {age0} of {n} patches ({100 * age0 / n:.1f} %); "
            f"certified {cert} ({100 * cert / n:.1f} %), of those {cert0} at age 0"
            + (f" ({100 * cert0 / cert:.1f} %)" if cert else "")
            + (f". A verified gain solved for the trigger state was ready at the trigger tick in {ready} of {trig} "
               f"triggers ({100 * ready / trig:.1f} %)" if trig else ""))


def student_summaries(results: list[StressResult]) -> list[str]:
    """One line per student, for comparing configurations: runs up, the ticks outside S after a
    patch's first summed over the runs, and the largest roll (mean over the runs, and the largest)."""
    lines = []
    for student in dict.fromkeys(r.student for r in results):
        rs = [r for r in results if r.student == student]
        up = sum(not r.fell for r in rs)
        rolls = [r.max_roll for r in rs]
        lines.append(f"{student}: {up} of {len(rs)} up; {sum(r.outside_S_late for r in rs)} ticks outside S after a "
                     f"patch's first; largest roll {sum(rolls) / len(rolls):.2f} rad on average, {max(rolls):.2f} at most")
    return lines


def parse_seeds(text: str) -> list[int]:
    """``"0,3,5-7"`` -> ``[0, 3, 5, 6, 7]`` (ranges inclusive); a clear ValueError otherwise."""
    seeds: list[int] = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise ValueError(f"--seeds wants integers or ranges like 0-79, comma-separated (got {part!r})") from None
        if b < a:
            raise ValueError(f"--seeds: the range {part!r} runs backwards")
        seeds.extend(range(a, b + 1))
    return seeds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="rtl teacher stress", description=__doc__.split("\n\n")[0])
    ap.add_argument("--students", default="random,max_vx", help=f"comma-separated, of: {', '.join(STUDENTS)}")
    ap.add_argument("--seeds", default="0,1",
                    help="comma-separated world seeds or ranges, e.g. 0-79 (the student is seeded alike)")
    ap.add_argument("--profile", default=None, help="teacher profile name or YAML path (default: default)")
    ap.add_argument("--world", default="wild")
    ap.add_argument("--max-time", type=float, default=60.0, help="sim seconds per run")
    ap.add_argument("--pushes", action=argparse.BooleanOptionalAction, default=False,
                    help="apply the world's push schedule too (default: off)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="teacher profile override, e.g. sets.teacher_d=[10,10,10,20,20,20] (repeatable)")
    ap.add_argument("--walk-set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="walking-layer override (locomotion.yaml), e.g. swing.apex_height=0.06 (repeatable)")
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel processes")
    ap.add_argument("--json", default=None, help="write the results here as JSON")
    ap.add_argument("--trace", default=None, metavar="DIR", help="write each run's ticks to DIR/<student>-seed<N>.csv")
    ap.add_argument("--worker", default="inline", choices=WORKERS,
                    help="the teacher's worker: inline (default: untimed, a seed gives the same run) or thread "
                         "(the robot's: wall-clock solve budgets and solving ahead, for the patch age at first action)")
    a = ap.parse_args(argv)
    try:
        opts = StressOptions(students=[s.strip() for s in a.students.split(",") if s.strip()],
                             seeds=parse_seeds(a.seeds), profile=a.profile,
                             world=a.world, max_time_s=a.max_time, pushes=a.pushes,
                             teacher_overrides=dotted_overrides(a.set),
                             locomotion_overrides=dotted_overrides(a.walk_set, "--walk-set"), trace_dir=a.trace,
                             worker=a.worker)
        opts.validate()
        if a.jobs < 1:
            raise ValueError(f"--jobs must be >= 1 (got {a.jobs})")
    except ValueError as err:
        print(f"rtl teacher stress: {err}", file=sys.stderr)
        return 2
    results = run(opts, jobs=a.jobs)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"options": asdict(opts), "runs": [asdict(r) | {"passed": r.passed} for r in results]},
                      fh, indent=1)
    return 0 if all(r.passed for r in results) else 1
