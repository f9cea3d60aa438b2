"""The walking benchmark (wired into `make bench` by the lead)."""
from __future__ import annotations

import math

from rtl_locomotion.bench_walking import bench_leg_controller


def test_bench_leg_controller_reports_percentiles() -> None:
    res = bench_leg_controller(n=150)
    assert res["n"] == 150 and not res["fallen"]
    for key in ("qp", "lsq", "tick"):
        p50, p99 = res[key]["p50"], res[key]["p99"]
        assert math.isfinite(p50) and 0.0 < p50 <= p99
    # generous bounds (shared 2-core CI machine); the targets are tick p99 < 2 ms, QP p99 < 0.5 ms
    assert res["tick"]["p99"] < 0.02 and res["qp"]["p99"] < 0.01
    assert res["qp"]["p50"] <= res["tick"]["p50"]
