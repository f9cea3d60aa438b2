"""Walking-layer benchmarks: stance QP vs. the closed-form alternative, one full controller tick."""
from __future__ import annotations

from rtl_locomotion.bench_walking import bench_leg_controller


def run(report) -> None:
    res = bench_leg_controller()
    qp, lsq, tick = res["qp"], res["lsq"], res["tick"]

    def us(p: dict) -> str:
        return f"{p['p50'] * 1e3:.3f} / {p['p99'] * 1e3:.3f} ms"

    report("walking: stance QP (OSQP, warm) p50 / p99", us(qp), "target p99 < 0.5 ms")
    report("walking: closed-form LSQ + clip p50 / p99", us(lsq),
           f"QP / LSQ at p50: {qp['p50'] / lsq['p50']:.1f} x (same {res['n']} recorded ticks)")
    report("walking: full leg-controller tick p50 / p99", us(tick), "target p99 < 2 ms")
    report("walking: in-process trot loop", f"{res['sim_speed']:.1f} x real time", "camera off, flat world")
