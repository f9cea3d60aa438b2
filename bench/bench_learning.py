"""Teacher and student benchmarks: LMI patch solve vs. the paper reference's approach; the patch age at
first action with the robot's teacher (thread worker, solve budgets) against bad students on the wild
course; student inference latency idle vs. while learning, and the update time."""
from __future__ import annotations

import io

AGE_TARGET = 0.99   # issue 5: the gain is ready at the trigger tick (age 0) in >= 99 % of the triggers


def patch_age_rows(report, seconds: float = 60.0) -> None:  # noqa: ANN001 - bench/run.py's report
    """The stress runs of the DDS bad-student test (random and max_vx, seed 0, `wild` profile) in the fast
    loop, with the teacher's thread worker: how old the gain was when each patch first acted."""
    from rtl_bringup.teacher_stress import StressOptions, first_action_counts, run, trigger_ready_counts

    opts = StressOptions(students=["random", "max_vx"], seeds=[0], profile="wild", max_time_s=seconds, worker="thread")
    results = run(opts, out=io.StringIO())
    n, age0, cert, cert0 = first_action_counts(results)
    trig, ready = trigger_ready_counts(results)
    share = age0 / n if n else float("nan")
    report("teacher: patch age 0 at first action (thread worker)", f"{age0} of {n} patches ({100 * share:.1f} %)",
           f"target >= {100 * AGE_TARGET:g} %: {'met' if share >= AGE_TARGET else 'MISSED'}; certified {cert}, "
           f"{cert0} of them at age 0; random + max_vx, wild course, {seconds:g} s each")
    report("teacher: a verified gain for the trigger state ready at the trigger tick (thread worker)",
           f"{ready} of {trig} triggers ({100 * ready / trig if trig else float('nan'):.1f} %)",
           "the same runs; where it did not act, no gain certified and an older verified one ranked clearly better")


def run(report) -> None:
    from rtl_locomotion import bench_teacher

    bench_teacher.run(report)
    patch_age_rows(report)
    from rtl_locomotion.student.bench_student import bench_student

    res = bench_student()
    report("student: inference p50 / p99, learner idle", f"{res['act_us_idle_p50']:.0f} / {res['act_us_idle_p99']:.0f} us",
           "target p99 < 2 ms")
    report("student: inference p50 / p99, learner busy",
           f"{res['act_us_learning_p50']:.0f} / {res['act_us_learning_p99']:.0f} us",
           f"max {res['act_us_learning_max'] / 1e3:.1f} ms; {res['updates_per_s_while_acting']:.0f} updates/s meanwhile")
    for batch, ms in res["update_ms"].items():
        value = ms if isinstance(ms, (int, float)) else ms.get("p50", next(iter(ms.values())))
        report(f"student: {res['algorithm']} update, batch {batch}", f"{float(value):.1f} ms",
               f"default batch {res['default_batch']}; learning runs beside acting")
