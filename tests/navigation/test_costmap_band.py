"""The cost map marched only as far as the planner reads it from the robot (CostMapResult.band):
inside the band the distances of a march over the whole grid, to the bit, and the same plan."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_navigation.bev_map import grid_from_mask
from rtl_navigation.costmap import CostMapBuilder
from rtl_navigation.nav_config import CostMapConfig, PlannerConfig, load_navigation_config
from rtl_navigation.navigator import Navigator
from rtl_navigation.planner import SplinePlanner

RES = 0.05
ORIGIN = (0.0, -3.0)
NY, NX = 120, 240        # 12 m x 6 m
REACH = PlannerConfig().vx * PlannerConfig().horizon_s   # m: what the default planner reads along a path


def _box(mask: np.ndarray, x0: float, x1: float, y0: float, y1: float) -> None:
    mask[int(round((y0 - ORIGIN[1]) / RES)):int(round((y1 - ORIGIN[1]) / RES)),
         int(round((x0 - ORIGIN[0]) / RES)):int(round((x1 - ORIGIN[0]) / RES))] = True


def _clutter(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Blocked mask with a dozen random boxes (none on the robot at x = 1) and a
    known mask with an unseen strip beyond the goal at x = 4.5."""
    rng = np.random.default_rng(seed)
    mask = np.zeros((NY, NX), bool)
    for _ in range(12):
        x, y = rng.uniform(2.0, 10.0), rng.uniform(-2.8, 2.8)
        _box(mask, x, x + rng.uniform(0.2, 1.0), y, y + rng.uniform(0.2, 1.0))
    known = np.ones((NY, NX), bool)
    known[:, int(7.0 / RES):int(8.0 / RES)] = False
    return mask, known


@pytest.mark.parametrize("mode", ["optimistic", "pessimistic"])
@pytest.mark.parametrize("seed", range(6))
def test_inside_the_band_the_map_and_the_plan_are_the_whole_grid_s(mode: str, seed: int) -> None:
    mask, known = _clutter(seed)
    grid = grid_from_mask(mask, RES, ORIGIN, 0.0, known)
    builder = CostMapBuilder(CostMapConfig(unknown_mode=mode))
    goal, robot = (4.5, 0.3), (1.0, -0.2, 0.1)
    full = builder.build(grid, goal)
    band = builder.build(grid, goal, (robot[0], robot[1], REACH))
    assert math.isinf(full.band) and math.isfinite(band.band)
    inside = np.isfinite(band.distance)
    assert inside.mean() < np.isfinite(full.distance).mean()          # it did march less ...
    assert np.array_equal(band.distance[inside], full.distance[inside])   # ... to the bit where it did
    assert np.all(np.isfinite(band.distance[full.distance < band.band - 2 * RES]))   # and missed nothing in it
    a = SplinePlanner(PlannerConfig()).plan(full, robot, 0.0)
    b = SplinePlanner(PlannerConfig()).plan(band, robot, 0.0)
    assert (a.status, a.best, a.vx, a.wz, a.cost) == (b.status, b.best, b.vx, b.wz, b.cost)
    assert band.reachable_from(robot[0], robot[1], 0.5) == full.reachable_from(robot[0], robot[1], 0.5)
    assert CostMapBuilder(CostMapConfig(unknown_mode=mode, band_margin=0.0)).build(
        grid, goal, (robot[0], robot[1], REACH)).band == math.inf          # band_margin 0: the whole grid


def test_a_detour_near_the_band_s_edge_is_marched_again_and_one_beyond_it_over_the_whole_grid() -> None:
    builder = CostMapBuilder(CostMapConfig(proximity_weight=0.0))
    extra = REACH + 2 * builder.cfg.band_margin
    # a wall across the straight line: the detour adds ~1.6 m, which the first band (straight line +
    # extra) reaches but not with the margin, so it is marched again to the robot's distance + extra
    mask = np.zeros((NY, NX), bool)
    _box(mask, 3.0, 3.1, -1.5, 1.5)
    goal, robot = (4.0, 0.0), (2.0, 0.0)
    full, band = builder.build(grid_from_mask(mask, RES, ORIGIN, 0.0), goal), \
        builder.build(grid_from_mask(mask, RES, ORIGIN, 0.0), goal, (*robot, REACH))
    ok, d = full.reachable_from(*robot, 0.5)
    assert ok and 2.0 + builder.cfg.band_margin < d <= 2.0 + extra       # reached by the first band, late
    assert band.reachable_from(*robot, 0.5) == (True, d)
    assert band.band == pytest.approx(d + extra)
    # the goal behind a wall open only at its far end: the first band does not reach the robot at all
    mask = np.zeros((NY, NX), bool)
    _box(mask, 3.0, 3.3, -3.0, 2.4)
    goal, robot = (3.8, -2.5), (2.4, -2.5)
    full = builder.build(grid_from_mask(mask, RES, ORIGIN, 0.0), goal)
    band = builder.build(grid_from_mask(mask, RES, ORIGIN, 0.0), goal, (*robot, REACH))
    ok, d = full.reachable_from(*robot, 0.5)
    assert ok and d > math.hypot(goal[0] - robot[0], goal[1] - robot[1]) + extra
    assert band.band == math.inf and np.array_equal(band.distance, full.distance)


def test_the_navigator_rebuilds_a_band_map_only_when_the_robot_nears_its_edge() -> None:
    mask, _ = _clutter(1)
    grid = grid_from_mask(mask, RES, ORIGIN, 0.0)
    nav = Navigator(load_navigation_config())
    goal = (11.0, 0.3)
    first = nav.costmap_for(lambda: grid, goal, ("a",), (2.0, 0.0))
    assert nav.costmap_builds == 1 and math.isfinite(first.band)
    assert nav.costmap_for(lambda: grid, goal, ("a",), (3.0, 0.0)) is first        # toward the goal: covered
    assert nav.costmap_for(lambda: grid, goal, ("b",), (2.5, 0.0)) is not None and nav.costmap_builds == 1
    margin = nav.cfg.costmap.band_margin
    back = nav.costmap_for(lambda: grid, goal, ("b",), (2.0 - 1.5 * margin, 0.0))     # away, past the margin
    assert nav.costmap_builds == 2 and back.band > first.band
    d = back.reachable_from(2.0 - 1.5 * margin, 0.0, 0.5)[1]
    assert d + REACH + margin <= back.band


def test_the_published_grid_marks_what_the_band_did_not_reach_unknown() -> None:
    mask, _ = _clutter(2)
    grid = grid_from_mask(mask, RES, ORIGIN, 0.0)
    cm = CostMapBuilder().build(grid, (4.5, 0.3), (1.0, 0.0, REACH))
    g = cm.to_occupancy_grid().data
    assert np.array_equal(g == -1, ~np.isfinite(cm.distance) & ~cm.blocked) and (g == -1).any()
    assert np.array_equal(g == 100, cm.blocked)
