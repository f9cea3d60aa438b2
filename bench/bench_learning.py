"""Teacher and student benchmarks: LMI patch solve vs. the paper reference's approach; student
inference latency idle vs. while learning, and the update time."""
from __future__ import annotations


def run(report) -> None:
    from rtl_locomotion import bench_teacher

    bench_teacher.run(report)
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
