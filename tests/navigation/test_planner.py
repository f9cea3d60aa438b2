"""Candidate-spline planner, waypoint manager and navigator (rtl_navigation.planner, .waypoints,
.navigator): candidates, outputs, limits, stops, and a kinematic unicycle driven around the
wild course on maps rasterised from the world's own obstacles."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from rtl_navigation.bev_map import grid_from_mask
from rtl_navigation.costmap import CostMapBuilder
from rtl_navigation.nav_config import PlannerConfig, WaypointConfig, load_navigation_config
from rtl_common.tracking import RateLimiter, ramped
from rtl_navigation.navigator import Navigator
from rtl_navigation.planner import SplinePlanner
from rtl_navigation.waypoints import WaypointManager
from rtl_navigation.world_raster import rasterise
from rtl_sim_bridge.world import generate_world, load_world_config

COURSE = [(3.0, 1.3), (6.0, -0.65), (9.0, -1.8), (12.0, 0.5)]
RES, ORIGIN = 0.05, (-2.0, -4.0)


def _free_grid(mask=None):
    mask = np.zeros((160, 340), bool) if mask is None else mask
    return grid_from_mask(mask, RES, ORIGIN, 0.2)


# ----------------------------------------------------------------------------- candidates
def test_candidates_are_250_splines_with_metric_step_sizes():
    p = SplinePlanner(PlannerConfig())
    assert len(p.params) == 250
    assert sorted(set(np.round(p.params[:, 0], 6))) == pytest.approx(PlannerConfig().step_sizes)
    assert np.abs(p.params[:, 1]).max() == pytest.approx(0.5) and np.abs(p.params[:, 2]).max() == pytest.approx(0.2)
    # spline ends: L metres away at bearing b (metres, not cells)
    ends = p.dense_xy[:, -1]
    np.testing.assert_allclose(np.hypot(ends[:, 0], ends[:, 1]), p.params[:, 0], atol=1e-9)
    np.testing.assert_allclose(np.arctan2(ends[:, 1], ends[:, 0]), p.params[:, 1], atol=1e-9)
    # samples every ~5 cm of arc up to the horizon 0.4 m/s * 1.5 s
    assert p.horizon == pytest.approx(0.6)
    steps = np.linalg.norm(np.diff(p.samples, axis=1), axis=2)
    assert steps.max() <= p.ds + 1e-3 and steps.min() >= 0.9 * p.ds
    # start tangent = robot heading
    np.testing.assert_allclose(p.dense_yaw[:, 0], 0.0, atol=1e-12)


def test_goal_ahead_left_right_and_limits():
    builder = CostMapBuilder()
    grid = _free_grid()
    cfg = PlannerConfig(wz_rate_limit=100.0, vx_rate_limit=100.0)
    ahead = SplinePlanner(cfg).plan(builder.build(grid, (5.0, 0.0)), (0.0, 0.0, 0.0), 0.0)
    assert ahead.status == "ok" and ahead.vx == pytest.approx(0.4) and abs(ahead.wz) < 0.05
    assert ahead.path.shape == (cfg.path_points, 3)
    np.testing.assert_allclose(ahead.path[0], [0.0, 0.0, 0.0], atol=1e-12)
    left = SplinePlanner(cfg).plan(builder.build(grid, (1.0, 3.0)), (0.0, 0.0, 0.0), 0.0)
    right = SplinePlanner(cfg).plan(builder.build(grid, (1.0, -3.0)), (0.0, 0.0, 0.0), 0.0)
    assert left.wz > 0.3 and right.wz < -0.3
    assert abs(left.wz) <= 0.7 + 1e-12 and abs(right.wz) <= 0.7 + 1e-12
    behind = SplinePlanner(cfg).plan(builder.build(grid, (-1.5, 0.2)), (0.0, 0.0, 0.0), 0.0)
    assert abs(behind.wz_target) == pytest.approx(0.7)                   # clipped


def test_wz_is_rate_limited():
    builder = CostMapBuilder()
    cm = builder.build(_free_grid(), (1.0, 3.0))                         # hard left
    planner = SplinePlanner(PlannerConfig(wz_rate_limit=1.0))
    out = [planner.plan(cm, (0.0, 0.0, 0.0), 0.2 * k) for k in range(6)]
    wz = [o.wz for o in out]
    assert all(o.wz_target == pytest.approx(0.7) for o in out)           # wants the full turn at once
    assert wz == pytest.approx([0.2, 0.4, 0.6, 0.7, 0.7, 0.7])            # gets 1 rad/s^2 * 0.2 s per plan
    lim = RateLimiter(1.0, 0.5)
    assert lim.step(-0.7, 0.1) == pytest.approx(0.4)


def test_vx_starts_and_brakes_at_its_rate_limit_but_stops_at_once_when_blocked():
    cm = CostMapBuilder().build(_free_grid(), (5.0, 0.0))
    planner = SplinePlanner(PlannerConfig(vx=0.4, vx_rate_limit=0.5))
    vx = [planner.plan(cm, (0.0, 0.0, 0.0), 0.2 * k).vx for k in range(6)]
    assert vx == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.4, 0.4])            # 0.5 m/s^2 * 0.2 s per plan
    braking = [planner.stop(1.2 + 0.2 * k, "done", "all waypoints").vx for k in range(5)]
    assert braking == pytest.approx([0.3, 0.2, 0.1, 0.0, 0.0])
    planner.plan(cm, (0.0, 0.0, 0.0), 2.4)
    assert planner.stop(2.6, "blocked", "rock").vx == 0.0                 # an obstacle: no braking distance
    assert planner.plan(cm, (0.0, 0.0, 0.0), 2.8).vx == pytest.approx(0.1)  # and it starts again from 0


def test_fixed_reference_ramps_from_standstill():
    assert [ramped(0.4, t, 1.0) for t in (0.0, 0.25, 1.0, 5.0)] == pytest.approx([0.0, 0.1, 0.4, 0.4])
    assert ramped(0.4, 0.0, 0.0) == 0.4


def test_blocked_all_round_stops():
    mask = np.zeros((160, 340), bool)
    yy, xx = np.mgrid[0:160, 0:340]
    r = np.hypot((xx + 0.5) * RES + ORIGIN[0], (yy + 0.5) * RES + ORIGIN[1])
    mask[(r > 0.45) & (r < 0.6)] = True                                  # ring around the robot
    cm = CostMapBuilder().build(grid_from_mask(mask, RES, ORIGIN, 0.0), (5.0, 0.0))
    res = SplinePlanner().plan(cm, (0.0, 0.0, 0.0), 0.0)
    assert res.status == "blocked" and res.vx == 0.0 and "stopping" in res.reason


def test_robot_inside_inflation_escapes():
    mask = np.zeros((160, 340), bool)
    mask[80, 42] = True                                                  # obstacle 0.125 m to the right-front
    grid = grid_from_mask(mask, RES, ORIGIN, 0.2)
    cm = CostMapBuilder().build(grid, (5.0, 0.0))
    assert cm.is_blocked(np.array([0.0]), np.array([0.02]))[0]
    res = SplinePlanner().plan(cm, (0.0, 0.02, 0.0), 0.0)
    assert res.status == "escaping" and res.vx > 0 and "inside an inflated obstacle" in res.reason


# ----------------------------------------------------------------------------- waypoints
def test_waypoints_in_order_reached_within_radius():
    wm = WaypointManager(WaypointConfig(waypoints=[[1.0, 0.0], [2.0, 0.0]], reach_radius=0.5))
    assert wm.update(1.9, 0.0).index == 0            # near the second: does not count, in order
    assert wm.update(0.6, 0.0).index == 1 and wm.reached == 1
    p = wm.update(2.4, 0.3)
    assert p.done and p.reached == 2 and p.goal is None and "done" in str(p)


def test_unreachable_waypoint_skip_policy():
    keep = WaypointManager(WaypointConfig(waypoints=[[1.0, 0.0], [2.0, 0.0]]))
    assert not keep.set_reachable(False, 0.0) and not keep.set_reachable(False, 100.0)
    assert keep.index == 0 and keep.progress().unreachable
    skip = WaypointManager(WaypointConfig(waypoints=[[1.0, 0.0], [2.0, 0.0]], skip_unreachable_after_s=2.0))
    assert not skip.set_reachable(False, 0.0) and not skip.set_reachable(False, 1.9)
    assert skip.set_reachable(False, 2.0) and skip.index == 1 and skip.skipped == 1 and skip.reached == 0


def test_navigator_after_the_last_waypoint_the_reference_is_zero():
    cfg = load_navigation_config(overrides={"waypoints": {"waypoints": [[1.0, 0.0]]},
                                            "planner": {"vx_rate_limit": 2.0}})
    nav = Navigator(cfg)
    grid = _free_grid()
    first = nav.step(0.0, (0.0, 0.0, 0.0), grid)
    assert first.status == "ok" and first.plan.vx == pytest.approx(0.4)
    done = nav.step(0.2, (0.8, 0.0, 0.0), grid)
    assert done.status == "done" and done.plan.wz == 0.0 and done.progress.done
    assert done.plan.vx == pytest.approx(0.0)                            # braked at 2 m/s^2 within 0.2 s


def test_navigator_unreachable_goal_stops_and_reports():
    mask = np.zeros((160, 340), bool)
    yy, xx = np.mgrid[0:160, 0:340]
    r = np.hypot((xx + 0.5) * RES + ORIGIN[0] - 3.0, (yy + 0.5) * RES + ORIGIN[1] - 1.3)
    mask[(r > 0.6) & (r < 0.8)] = True                                   # waypoint 1 walled in
    nav = Navigator(load_navigation_config())
    step = nav.step(0.0, (0.0, 0.0, 0.0), grid_from_mask(mask, RES, ORIGIN, 0.2))
    assert step.status == "unreachable" and step.plan.vx == 0.0
    assert "no path" in step.reason and step.progress.unreachable


def test_navigator_waypoint_inside_an_obstacle_is_snapped():
    mask = np.zeros((160, 340), bool)
    mask[_cell(3.0, 1.3)] = True                                         # one raw cell on waypoint 1
    nav = Navigator(load_navigation_config())
    step = nav.step(0.0, (0.0, 0.0, 0.0), grid_from_mask(mask, RES, ORIGIN, 0.2))
    assert step.status == "goal_snapped" and step.plan.vx > 0
    assert "inside an obstacle" in step.reason
    assert math.hypot(step.costmap.goal[0] - 3.0, step.costmap.goal[1] - 1.3) <= 0.5


def _cell(x: float, y: float) -> tuple[int, int]:
    return int((y - ORIGIN[1]) / RES), int((x - ORIGIN[0]) / RES)


# ----------------------------------------------------------------------------- the course
@dataclass
class Drive:
    reached: int
    time: float
    in_obstacle_steps: int
    min_clearance: float


def _drive(mask: np.ndarray, seconds: float = 90.0) -> Drive:
    """Kinematic unicycle at 50 Hz following the navigator's (vx, wz), re-planned at 5 Hz."""
    cfg = load_navigation_config()
    grid = grid_from_mask(mask, RES, ORIGIN, cfg.map.inflation_radius)
    nav = Navigator(cfg)
    ys, xs = np.nonzero(mask)
    ox, oy = ORIGIN[0] + (xs + 0.5) * RES, ORIGIN[1] + (ys + 0.5) * RES
    x = y = yaw = 0.0
    vx = wz = 0.0
    dt, hits, clearance = 0.02, 0, math.inf
    steps_per_plan = int(round(1.0 / (cfg.planner.replan_hz * dt)))
    t = 0.0
    for k in range(int(seconds / dt)):
        t = k * dt
        if k % steps_per_plan == 0:
            step = nav.step(t, (x, y, yaw), grid)
            assert step.status in ("ok", "escaping", "goal_snapped", "done"), step.reason
            vx, wz = step.plan.vx, step.plan.wz
            if step.progress.done:
                break
        x += vx * math.cos(yaw) * dt
        y += vx * math.sin(yaw) * dt
        yaw += wz * dt
        r, c = _cell(x, y)
        hits += int(mask[r, c])
        clearance = min(clearance, float(np.min(np.hypot(ox - x, oy - y))) if len(ox) else math.inf)
    return Drive(nav.waypoints.reached, t, hits, clearance)


def _world_mask(seed: int, extra: list[tuple[float, float, float]] = ()) -> np.ndarray:
    cfg = load_navigation_config().map
    world = generate_world(load_world_config("wild"), seed)
    mask, origin = rasterise(world.static_obstacles, RES, cfg.x_range, cfg.y_range)
    assert origin == ORIGIN
    yy, xx = np.mgrid[0:mask.shape[0], 0:mask.shape[1]]
    for cx, cy, r in extra:
        mask |= np.hypot(ORIGIN[0] + (xx + 0.5) * RES - cx, ORIGIN[1] + (yy + 0.5) * RES - cy) <= r
    return mask


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unicycle_reaches_all_four_waypoints(seed):
    d = _drive(_world_mask(seed))
    assert d.reached == 4 and d.in_obstacle_steps == 0, d
    assert d.time < 60.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unicycle_detours_around_obstacles_on_the_straight_line(seed):
    """Extra 0.3 m-radius rocks in the middle of every segment force real detours."""
    path = np.vstack([[0.0, 0.0], COURSE])
    extra = [(*(0.5 * (a + b)), 0.3) for a, b in zip(path[:-1], path[1:])]
    d = _drive(_world_mask(seed, extra))
    assert d.reached == 4 and d.in_obstacle_steps == 0, d
    assert d.min_clearance >= 0.1, d


def test_navigator_with_its_own_map_and_clouds():
    nav = Navigator(load_navigation_config())
    xs, ys = np.meshgrid(np.arange(0.0, 4.0, 0.03), np.arange(-1.5, 1.5, 0.03))
    ground = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    rock = np.array([[1.5 + dx, 0.4 + dy, 0.3] for dx in (-0.05, 0.0, 0.05) for dy in (-0.05, 0.0, 0.05)])
    assert nav.add_cloud(np.vstack([ground, rock]), 1.0, 1.0).ok
    assert not nav.add_cloud(ground + [0.0, 0.0, 1.0], 0.0, 1.0).ok          # stale: map kept
    step = nav.step(1.0, (0.0, 0.0, 0.0))
    assert step.status == "ok" and step.plan.vx > 0
    assert step.costmap.is_blocked(np.array([1.5]), np.array([0.4]))[0]
    assert nav.step(1.2, (0.08, 0.0, 0.0)).status == "ok" and nav.costmap_builds == 1   # same map: cached
    nav.add_cloud(ground, 1.3, 1.3)                     # a new cloud, no new obstacle: no Fast Marching
    again = nav.step(1.4, (0.16, 0.0, 0.0))
    assert nav.costmap_builds == 1 and again.costmap.stamp == 1.3
    assert np.array_equal(again.costmap.cost, step.costmap.cost)
    rock2 = rock + [0.8, -0.8, 0.0]
    nav.add_cloud(np.vstack([ground, rock2]), 1.5, 1.5)  # a new obstacle: rebuilt, and it is in the map
    third = nav.step(1.6, (0.24, 0.0, 0.0))
    assert nav.costmap_builds == 2
    assert third.costmap.is_blocked(np.array([2.3]), np.array([-0.4]))[0]
    assert not step.costmap.is_blocked(np.array([2.3]), np.array([-0.4]))[0]
