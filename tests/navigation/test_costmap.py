"""Fast Marching cost map (rtl_navigation.costmap): distances, unknown cells, goals in obstacles,
unreachable goals."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_navigation.bev_map import OCCUPIED, UNKNOWN, OccupancyGridData, grid_from_mask
from rtl_navigation.costmap import CostMapBuilder
from rtl_navigation.nav_config import CostMapConfig

RES = 0.05
ORIGIN = (0.0, -2.0)
NY, NX = 80, 120         # 6 m x 4 m


def _grid(mask: np.ndarray | None = None, known: np.ndarray | None = None) -> OccupancyGridData:
    mask = np.zeros((NY, NX), bool) if mask is None else mask
    return grid_from_mask(mask, RES, ORIGIN, 0.0, known)


def _cells(x0, x1, y0, y1) -> tuple[slice, slice]:
    """Row and column slices of the world box [x0, x1) x [y0, y1)."""
    return (slice(int(round((y0 - ORIGIN[1]) / RES)), int(round((y1 - ORIGIN[1]) / RES))),
            slice(int(round((x0 - ORIGIN[0]) / RES)), int(round((x1 - ORIGIN[0]) / RES))))


def test_distance_in_free_space_is_euclidean():
    cm = CostMapBuilder(CostMapConfig(proximity_weight=0.0)).build(_grid(), (5.0, 0.0))
    assert cm.status == "ok"
    for x, y in ((1.0, 0.0), (1.0, 1.5), (3.0, -1.5)):
        ok, d = cm.reachable_from(x, y, 0.0)
        assert ok
        assert d == pytest.approx(math.hypot(x - 5.0, y) - 0.1, abs=0.06)


def test_wall_makes_the_distance_geodesic_and_adds_proximity():
    mask = np.zeros((NY, NX), bool)
    mask[_cells(2.5, 2.7, -1.2, 2.0)] = True               # wall, open below y = -1.2
    cm = CostMapBuilder(CostMapConfig()).build(_grid(mask), (5.0, 1.0))
    ok, d = cm.reachable_from(1.0, 1.0, 0.0)
    assert ok and d > 4.0 + 1.0                             # around the wall's end, not 4 m straight
    assert cm.sample(np.array([2.6]), np.array([0.0]))[0] == pytest.approx(cm.high_cost)
    assert cm.is_blocked(np.array([2.6]), np.array([0.0]))[0]
    # proximity: 4 cells (0.2 m, centre to centre) from the wall costs (1 - 0.2 / 0.5)^2 = 0.36 more
    near = cm.cost[_cells(2.3, 2.35, 0.0, 0.05)].item() - cm.distance[_cells(2.3, 2.35, 0.0, 0.05)].item()
    far = cm.cost[_cells(1.0, 1.05, 0.0, 0.05)].item() - cm.distance[_cells(1.0, 1.05, 0.0, 0.05)].item()
    assert near == pytest.approx(0.36, abs=1e-3) and far == pytest.approx(0.0, abs=1e-6)


def test_enclosed_goal_is_unreachable():
    mask = np.zeros((NY, NX), bool)
    mask[_cells(3.5, 4.5, -0.5, 0.5)] = True
    mask[_cells(3.6, 4.4, -0.4, 0.4)] = False                # hollow box around the goal
    cm = CostMapBuilder().build(_grid(mask), (4.0, 0.0))
    assert cm.status == "ok"                                 # the goal cell itself is free...
    ok, d = cm.reachable_from(1.0, 0.0, 0.5)
    assert not ok and d == math.inf                          # ...but not from outside
    assert cm.to_occupancy_grid().data[_cells(1.0, 1.05, 0.0, 0.05)].item() == 100


def test_goal_inside_an_obstacle_is_snapped_or_unreachable():
    mask = np.zeros((NY, NX), bool)
    mask[_cells(3.8, 4.2, -0.2, 0.2)] = True                  # 0.4 m block, goal at its centre
    cm = CostMapBuilder(CostMapConfig(goal_snap_radius=0.5)).build(_grid(mask), (4.0, 0.0))
    assert cm.status == "goal_snapped" and "inside an obstacle" in cm.reason
    assert not cm.is_blocked(np.array([cm.goal[0]]), np.array([cm.goal[1]]))[0]
    assert math.hypot(cm.goal[0] - 4.0, cm.goal[1]) <= 0.5
    assert cm.reachable_from(1.0, 0.0, 0.0)[0]
    big = np.zeros((NY, NX), bool)
    big[_cells(3.0, 5.0, -1.0, 1.0)] = True                   # 2 m block: nothing free within 0.5 m
    cm = CostMapBuilder(CostMapConfig(goal_snap_radius=0.5)).build(_grid(big), (4.0, 0.0))
    assert cm.status == "goal_in_obstacle" and "unreachable" in cm.reason
    assert not cm.reachable_from(1.0, 0.0, 0.5)[0]


def test_goal_outside_the_map():
    cm = CostMapBuilder().build(_grid(), (50.0, 0.0))
    assert cm.status == "goal_outside_map" and not cm.goal_reachable_somewhere


def test_unknown_cells_optimistic_pessimistic_blocked():
    known = np.ones((NY, NX), bool)
    known[_cells(2.0, 3.0, -2.0, 2.0)] = False                # an unknown band across the map
    grid = _grid(known=known)
    assert (grid.data == UNKNOWN).sum() == known.size - known.sum()
    d = {}
    for mode, speed in (("optimistic", 0.25), ("pessimistic", 0.25), ("pessimistic", 0.0)):
        cm = CostMapBuilder(CostMapConfig(unknown_mode=mode, unknown_speed=speed)).build(grid, (5.0, 0.0))
        d[(mode, speed)] = cm.reachable_from(1.0, 0.0, 0.0)
    assert d[("optimistic", 0.25)][1] == pytest.approx(3.9, abs=0.06)
    assert d[("pessimistic", 0.25)][1] == pytest.approx(2.9 + 1.0 / 0.25, abs=0.1)   # 1 m of unknown at 1/4 speed
    assert d[("pessimistic", 0.0)] == (False, math.inf)                            # unknown = wall


def test_navigator_rebuilds_when_what_the_build_reads_changes():
    """The navigator's cost-map cache: an unknown cell turning free matters only where unknown cells
    are slowed down; a new obstacle or goal always does."""
    from rtl_navigation.nav_config import load_navigation_config
    from rtl_navigation.navigator import Navigator

    known = np.ones((NY, NX), bool)
    known[_cells(2.0, 3.0, -2.0, 2.0)] = False
    more_known = known.copy()
    more_known[_cells(2.0, 2.5, -2.0, 2.0)] = True            # half the unknown band seen free
    wall = np.zeros((NY, NX), bool)
    wall[_cells(4.0, 4.2, -1.0, 1.0)] = True
    for mode, speed, rebuilds in (("optimistic", 0.25, False), ("pessimistic", 0.25, True),
                                  ("pessimistic", 0.0, True)):
        cfg = load_navigation_config()
        cfg.costmap.unknown_mode, cfg.costmap.unknown_speed = mode, speed
        nav = Navigator(cfg)
        first = nav.costmap_for(lambda: _grid(known=known), (5.0, 0.0), ("a",))
        assert nav.costmap_for(lambda: _grid(known=known), (5.0, 0.0), ("a",)) is first   # same key
        second = nav.costmap_for(lambda: _grid(known=more_known), (5.0, 0.0), ("b",))
        assert nav.costmap_builds == 1 + rebuilds, mode
        direct = CostMapBuilder(cfg.costmap).build(_grid(known=more_known), (5.0, 0.0))
        assert np.array_equal(second.cost, direct.cost)      # cached or not, the map of this grid
        nav.costmap_for(lambda: _grid(wall, more_known), (5.0, 0.0), ("c",))
        nav.costmap_for(lambda: _grid(wall, more_known), (5.0, 1.0), ("d",))
        assert nav.costmap_builds == 3 + rebuilds, mode


def test_costmap_grid_for_publishing():
    mask = np.zeros((NY, NX), bool)
    mask[_cells(2.5, 2.7, -1.0, 1.0)] = True
    g = CostMapBuilder().build(_grid(mask), (5.0, 0.0)).to_occupancy_grid()
    assert g.data.dtype == np.int8 and g.data.min() >= 0 and g.data.max() == OCCUPIED
    assert g.data[_cells(4.95, 5.0, 0.0, 0.05)].item() == 0                # lowest at the goal
