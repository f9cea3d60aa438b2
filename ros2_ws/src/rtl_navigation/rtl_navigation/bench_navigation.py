"""Benchmarks of sensing and navigation (one thread, wall clock; for ``make bench`` only).

:func:`bench_navigation` returns a dict:

- ``costmap_plan_ms_p50`` / ``_p99``: one re-plan with a cost map rebuilt from scratch (Fast
  Marching + proximity) and the 250-candidate plan, on the full-course map (the wild world's
  static obstacles rasterised, every cell known) at the default 5 cm over 17 m x 8 m;
  ``costmap_ms_p50`` and ``plan_ms_p50`` split it;
- ``costmap_band_ms_p50`` / ``_p99``: the same cost maps marched only as far as the planner reads them
  from the robot (as the navigator builds them), on the same states; ``band_cells`` the mean share of
  cells marched, ``band_same_plans`` how many of the plans equal the whole grid's;
- ``cloud_ms_mean`` / ``map_update_ms_mean`` / ``map_update_ms_p99``: per depth frame of the
  default camera along the first 3 m of the course: camera points -> world (transform, ROI, voxel)
  and the map update including the occupancy recomputation (erosion, inflation, int8 grid);
- ``estimator_predict_us`` / ``estimator_correct_us`` / ``estimator_step_us``: one IMU
  prediction, one leg correction, and their sum, on samples recorded from the simulator.

:func:`run` prints the same through a ``report(name, value, note)`` callback (``bench/run.py``).
"""
from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np


def _pct(ts: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(ts) * 1e3, q))


def bench_navigation(seed: int = 0, n_plans: int = 60, n_estimator: int = 500) -> dict[str, Any]:
    import mujoco

    from rtl_locomotion.joint_hold import hold_targets, load_joint_hold_config
    from rtl_navigation.bev_map import BevMap, grid_from_mask
    from rtl_navigation.costmap import CostMapBuilder
    from rtl_navigation.nav_config import load_navigation_config
    from rtl_navigation.planner import SplinePlanner
    from rtl_navigation.world_raster import rasterise
    from rtl_sensing.cloud import CloudProcessor
    from rtl_sensing.estimator import StateEstimator
    from rtl_sim_bridge.sim_config import load_sim_config
    from rtl_sim_bridge.simulator import Simulator

    cfg = load_navigation_config()
    sim = Simulator(load_sim_config(overrides={"seed": seed}))
    world = sim.world
    out: dict[str, Any] = {}

    # -- clouds and map updates along the first segment ------------------------------------
    proc = CloudProcessor(robot=sim.robot_cfg)
    bev = BevMap(cfg.map)
    wp = np.asarray(world.waypoints[0], dtype=float)
    direction = wp / np.linalg.norm(wp)
    heading = math.atan2(direction[1], direction[0])
    z0 = float(sim.data.qpos[2])
    t_cloud, t_map, n_pts = [], [], []
    for s in np.arange(0.0, 3.0, 0.1):
        x, y = s * direction
        sim.data.qpos[0:3] = (x, y, z0 + float(world.ground_height(x, y)))
        sim.data.qpos[3:7] = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))
        mujoco.mj_forward(sim.model, sim.data)
        pts = sim.camera_points()
        gt = sim.ground_truth()
        t0 = time.perf_counter()
        res = proc.process(pts, 0.0, 0.0, gt.pos, gt.quat_wxyz)
        t1 = time.perf_counter()
        bev.update(res.points, 0.0, 0.0)
        bev.occupancy()
        t2 = time.perf_counter()
        t_cloud.append(t1 - t0)
        t_map.append(t2 - t1)
        n_pts.append(len(pts))
    out["cloud_points"] = int(np.mean(n_pts))
    out["cloud_ms_mean"] = float(np.mean(t_cloud) * 1e3)
    out["map_update_ms_mean"] = float(np.mean(t_map) * 1e3)
    out["map_update_ms_p99"] = _pct(t_map, 99)

    # -- cost map + plan on the full-course map --------------------------------------------
    mask, origin = rasterise(world.static_obstacles, cfg.map.resolution, cfg.map.x_range, cfg.map.y_range)
    grid = grid_from_mask(mask, cfg.map.resolution, origin, cfg.map.inflation_radius)
    builder = CostMapBuilder(cfg.costmap)
    planner, twin = SplinePlanner(cfg.planner), SplinePlanner(cfg.planner)
    path = np.vstack([[0.0, 0.0], np.asarray(world.waypoints, dtype=float)])
    t_cm, t_plan, t_both, t_band, band_cells, same = [], [], [], [], [], 0
    builder.build(grid, tuple(path[1]))          # warm-up
    for k in range(n_plans):
        seg = k % (len(path) - 1)
        frac = (k // (len(path) - 1)) / max(n_plans // (len(path) - 1), 1)
        p = path[seg] + frac * (path[seg + 1] - path[seg])
        yaw = math.atan2(*(path[seg + 1] - path[seg])[::-1])
        t0 = time.perf_counter()
        cm = builder.build(grid, tuple(path[seg + 1]))
        t1 = time.perf_counter()
        whole = planner.plan(cm, (p[0], p[1], yaw), 0.2 * k)
        t2 = time.perf_counter()
        t_cm.append(t1 - t0)
        t_plan.append(t2 - t1)
        t_both.append(t2 - t0)
        t0 = time.perf_counter()
        banded = builder.build(grid, tuple(path[seg + 1]), (p[0], p[1], planner.horizon))
        t_band.append(time.perf_counter() - t0)
        band_cells.append(float(np.isfinite(banded.distance).sum()) / max(float(np.isfinite(cm.distance).sum()), 1.0))
        again = twin.plan(banded, (p[0], p[1], yaw), 0.2 * k)     # the same history as ``planner``
        same += (again.best, again.cost, again.vx, again.wz) == (whole.best, whole.cost, whole.vx, whole.wz)
    out["grid_cells"] = int(grid.data.size)
    out["costmap_plan_ms_p50"] = _pct(t_both, 50)
    out["costmap_plan_ms_p99"] = _pct(t_both, 99)
    out["costmap_ms_p50"] = _pct(t_cm, 50)
    out["plan_ms_p50"] = _pct(t_plan, 50)
    out["costmap_band_ms_p50"] = _pct(t_band, 50)
    out["costmap_band_ms_p99"] = _pct(t_band, 99)
    out["band_cells"] = float(np.mean(band_cells))
    out["band_same_plans"] = f"{same} of {n_plans}"

    # -- estimator step ----------------------------------------------------------------------
    sim.reset()
    tg = hold_targets(load_joint_hold_config(), sim.robot_cfg)
    imus, legs = [], []
    for _ in range(n_estimator):
        sim.submit_command(list(tg.names), tg.q, tg.dq, tg.kp, tg.kd, tg.tau_ff)
        sim.step(5)
        imus.append(sim.imu())
        q, dq, _ = sim.joint_state()
        contacts, _ = sim.foot_contacts()
        legs.append((sim.time, q, dq, contacts))
    est = StateEstimator(robot=sim.robot_cfg)
    t_pred, t_corr = [], []
    for imu, (stamp, q, dq, contacts) in zip(imus, legs):
        t0 = time.perf_counter()
        est.predict(imu.stamp, imu.quat_wxyz, imu.gyro, imu.acc)
        t1 = time.perf_counter()
        est.correct(stamp, q, dq, contacts)
        t2 = time.perf_counter()
        t_pred.append(t1 - t0)
        t_corr.append(t2 - t1)
    out["estimator_predict_us"] = float(np.median(t_pred) * 1e6)
    out["estimator_correct_us"] = float(np.median(t_corr) * 1e6)
    out["estimator_step_us"] = out["estimator_predict_us"] + out["estimator_correct_us"]
    return out


def run(report: Callable[[str, str, str], None]) -> dict[str, Any]:
    """``bench/run.py`` section: one row per number."""
    r = bench_navigation()
    report("nav: cost map + plan per re-plan p50 / p99",
           f"{r['costmap_plan_ms_p50']:.1f} / {r['costmap_plan_ms_p99']:.1f} ms",
           f"target <= 30 ms ({r['grid_cells']} cells; cost map {r['costmap_ms_p50']:.1f} (Fast Marching + proximity)"
           f" + plan {r['plan_ms_p50']:.2f} ms)")
    report("nav: cost map marched to the planner's band p50 / p99",
           f"{r['costmap_band_ms_p50']:.1f} / {r['costmap_band_ms_p99']:.1f} ms",
           f"{r['costmap_ms_p50'] / r['costmap_band_ms_p50']:.1f}x faster at p50 than the whole grid; "
           f"{100 * r['band_cells']:.0f} % of its cells; the same plan in {r['band_same_plans']}")
    report("nav: map update per cloud mean / p99", f"{r['map_update_ms_mean']:.2f} / {r['map_update_ms_p99']:.2f} ms",
           f"cloud to world {r['cloud_ms_mean']:.2f} ms, {r['cloud_points']} points")
    report("sensing: estimator step (predict + correct)", f"{r['estimator_step_us']:.0f} us",
           f"predict {r['estimator_predict_us']:.0f} + correct {r['estimator_correct_us']:.0f} us")
    return r


if __name__ == "__main__":
    import json
    print(json.dumps(bench_navigation(), indent=1))
