"""bench_navigation runs and reports every number (speed targets are checked by `make bench`,
not here)."""
from __future__ import annotations

import math

from rtl_navigation.bench_navigation import bench_navigation, run

KEYS = ("costmap_plan_ms_p50", "costmap_plan_ms_p99", "costmap_ms_p50", "plan_ms_p50", "cloud_ms_mean",
        "map_update_ms_mean", "map_update_ms_p99", "estimator_predict_us", "estimator_correct_us",
        "estimator_step_us", "costmap_band_ms_p50", "costmap_band_ms_p99", "band_cells")


def test_bench_navigation_reports_every_number():
    r = bench_navigation(n_plans=8, n_estimator=50)
    for key in KEYS:
        assert math.isfinite(r[key]) and r[key] > 0.0, key
    assert r["grid_cells"] == 340 * 160 and r["cloud_points"] > 500
    assert r["band_cells"] < 1.0 and r["band_same_plans"] == "8 of 8"   # the band marched less, planned the same


def test_run_reports_rows(monkeypatch):
    import rtl_navigation.bench_navigation as b
    monkeypatch.setattr(b, "bench_navigation", lambda: {k: 1.0 for k in KEYS} | {"grid_cells": 1, "cloud_points": 1,
                                                                                   "band_same_plans": "1 of 1"})
    rows = []
    run(lambda name, value, note: rows.append((name, value, note)))
    assert len(rows) == 4 and all(v for _, v, _ in rows)
