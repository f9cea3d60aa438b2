"""BEV height grid and occupancy (rtl_navigation.bev_map): the wild world seen by the real camera
along the first 3 m of the course, synthetic clouds, grid conventions, bad clouds, rolling."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rtl_common.config import ConfigError
from rtl_navigation.bev_map import FREE, OCCUPIED, UNKNOWN, BevMap, disc_kernel, grid_from_mask
from rtl_navigation.nav_config import MapConfig, NavigationConfig, load_navigation_config
from rtl_navigation.world_raster import footprint_mask
from rtl_sensing.cloud import CloudProcessor
from rtl_sim_bridge.sim_config import load_sim_config
from rtl_sim_bridge.simulator import Simulator
from rtl_sim_bridge.world import distance_to_path


def test_config_defaults_and_validation():
    assert load_navigation_config() == NavigationConfig()
    with pytest.raises(ConfigError):
        load_navigation_config(overrides={"map": {"resolution": 0.0}})
    with pytest.raises(ConfigError):
        load_navigation_config(overrides={"map": {"x_range": [0.0, 0.1]}})


# ----------------------------------------------------------------------------- from the world
def _walk_first_segment(seed: int) -> tuple[BevMap, object, np.ndarray]:
    """Ray-cast the real camera from poses along origin -> waypoint 1 (every 0.25 m, looking
    ahead and 0.7 rad to each side), fuse with the true pose."""
    sim = Simulator(load_sim_config(overrides={"seed": seed}))
    world = sim.world
    proc = CloudProcessor(robot=sim.robot_cfg)
    bev = BevMap(load_navigation_config().map)
    wp = np.asarray(world.waypoints[0], dtype=float)
    direction = wp / np.linalg.norm(wp)
    heading = math.atan2(direction[1], direction[0])
    z0 = world.start_pose[2]
    for s in np.arange(0.0, 3.01, 0.25):
        for dyaw in (-0.7, 0.0, 0.7):
            x, y = s * direction
            yaw = heading + dyaw
            sim.data.qpos[0:3] = (x, y, z0 + float(world.ground_height(x, y)))
            sim.data.qpos[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            mujoco.mj_forward(sim.model, sim.data)
            gt = sim.ground_truth()
            res = proc.process(sim.camera_points(), 0.0, 0.0, gt.pos, gt.quat_wxyz)
            assert res.ok, res.reason
            assert bev.update(res.points, 0.0, 0.0).ok
    return bev, world, np.array([[0.0, 0.0], wp])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_map_of_the_first_3_m_matches_the_world(seed):
    bev, world, walked = _walk_first_segment(seed)
    grid = bev.occupancy()
    X, Y = grid.cell_centres()
    xs, ys = X[0], Y[:, 0]
    occupied, known = bev.occupied, bev.known
    checked = 0
    for o in world.static_obstacles:                       # rocks (0.15-0.4 m) and trees
        gap = float(distance_to_path(walked, o.pos[0], o.pos[1])) - o.footprint_radius
        if gap > 2.0:
            continue
        fp = footprint_mask(o, xs, ys)
        seen = known[fp]
        assert occupied[fp].sum() >= 1, f"{o.name} ({o.shape}) at {o.pos[:2]}: no obstacle cell"
        assert occupied[fp].sum() >= 0.6 * seen.sum(), f"{o.name}: {occupied[fp].sum()} of {seen.sum()} seen cells"
        cx, cy = grid.cell_of(o.pos[0], o.pos[1])[::-1]
        assert grid.data[cy, cx] == OCCUPIED, f"{o.name}: centre not occupied in the inflated grid"
        checked += 1
    assert checked >= 2
    # Open ground: known cells within 2 m of the path, farther than the inflation (+ 5 cm) from
    # every obstacle and stone footprint, are free (0) in the published grid.
    margin = bev.cfg.inflation_radius + 0.05
    near_anything = np.zeros_like(known)
    for o in world.obstacles:
        near_anything |= footprint_mask(o, xs, ys, margin)
    open_ground = (distance_to_path(walked, X, Y) <= 2.0) & known & ~near_anything
    assert open_ground.sum() > 3000
    not_free = np.count_nonzero(grid.data[open_ground] != FREE)
    assert not_free == 0, f"{not_free} open-ground cells not free"


# ----------------------------------------------------------------------------- synthetic
def _plane(x0, x1, y0, y1, z, step=0.02) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(x0, x1, step), np.arange(y0, y1, step))
    return np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)], axis=1)


def _cfg(**kw) -> MapConfig:
    base = dict(resolution=0.05, x_range=[0.0, 4.0], y_range=[-1.0, 1.0], inflation_radius=0.1)
    base.update(kw)
    return MapConfig(**base)


def test_occupancy_by_height_above_local_ground():
    bev = BevMap(_cfg())
    ground = _plane(0.0, 3.0, -1.0, 1.0, 0.03)                  # ground at z = 3 cm (not 0)
    tall = _plane(1.0, 1.2, -0.1, 0.1, 0.03 + 0.20)             # 20 cm block: obstacle
    low = _plane(2.0, 2.2, -0.1, 0.1, 0.03 + 0.06)              # 6 cm stone: free
    assert bev.update(np.vstack([ground, tall, low]), 1.0, 1.0).ok
    g = bev.occupancy()
    assert g.data.dtype == np.int8 and g.data.shape == (40, 80)
    assert g.origin == (0.0, -1.0) and g.resolution == 0.05 and g.frame_id == "odom"
    row, col = g.cell_of(1.1, 0.0)
    assert g.data[row, col] == OCCUPIED and bev.occupied[row, col]
    row, col = g.cell_of(2.1, 0.0)
    assert g.data[row, col] == FREE
    assert bev.ground[row, col] == pytest.approx(0.03, abs=1e-6)
    row, col = g.cell_of(3.5, 0.0)                               # never seen
    assert g.data[row, col] == UNKNOWN
    # inflation: 0.1 m around the block's raw cells
    row, col = g.cell_of(1.27, 0.0)
    assert not bev.occupied[row, col] and g.data[row, col] == OCCUPIED
    row, col = g.cell_of(1.4, 0.0)
    assert g.data[row, col] == FREE


def test_row_zero_is_lowest_y():
    bev = BevMap(_cfg())
    bev.update(np.array([[0.52, -0.97, 0.0]]), 0.0, 0.0)
    g = bev.occupancy()
    assert g.data[0, 10] == FREE and (g.data == FREE).sum() == 1       # row 0 = y in [-1, -0.95)


def test_max_height_accumulates_over_clouds():
    bev = BevMap(_cfg(inflation_radius=0.0))
    bev.update(np.vstack([_plane(0.0, 2.0, -1.0, 1.0, 0.0), [[1.01, 0.01, 0.05]]]), 0.0, 0.0)
    row, col = bev.cell_of(1.01, 0.01)
    assert bev.height[row, col] == pytest.approx(0.05)
    assert not bev.occupied[row, col]
    bev.update(np.array([[1.02, 0.02, 0.30]]), 0.1, 0.1)
    assert bev.height[row, col] == pytest.approx(0.30) and bev.occupied[row, col]
    bev.update(np.array([[1.02, 0.02, 0.10]]), 0.2, 0.2)               # lower later point: max kept
    assert bev.height[row, col] == pytest.approx(0.30)


@pytest.mark.parametrize("case, status", [
    ("empty", "empty"), ("all_nan", "all_nan"), ("stale", "stale"), ("future", "future"), ("outside", "outside")])
def test_bad_clouds_keep_the_last_map(case, status):
    bev = BevMap(_cfg())
    bev.update(_plane(0.0, 2.0, -1.0, 1.0, 0.0), 5.0, 5.0)
    before = bev.occupancy().data.copy()
    pts, stamp, now = _plane(2.0, 3.0, -1.0, 1.0, 0.5), 5.0, 5.1
    if case == "empty":
        pts = np.zeros((0, 3))
    elif case == "all_nan":
        pts = np.full((10, 3), np.nan)
    elif case == "stale":
        stamp = now - 1.0
    elif case == "future":
        stamp = now + 0.5
    elif case == "outside":
        pts = pts + [20.0, 0.0, 0.0]
    up = bev.update(pts, stamp, now)
    assert not up.ok and up.status == status and "keeping the last map" in up.reason
    np.testing.assert_array_equal(bev.occupancy().data, before)
    assert bev.counts[status] == 1


def test_nan_points_are_dropped():
    bev = BevMap(_cfg())
    pts = np.vstack([_plane(0.0, 1.0, -0.5, 0.5, 0.0), [[np.nan, 0.0, 0.0], [1.0, np.inf, 0.0]]])
    up = bev.update(pts, 0.0, 0.0)
    assert up.ok and "2 non-finite dropped" in up.reason


def test_rolling_window_keeps_world_anchored_cells():
    cfg = _cfg(follow_robot=True, recenter_margin=0.5, inflation_radius=0.0)
    bev = BevMap(cfg)
    bev.update(np.array([[2.52, 0.02, 0.3], [0.3, 0.0, 0.0]]), 0.0, 0.0)
    assert not bev.follow(2.0, 0.0)                     # 2 m from both x edges: no shift
    assert bev.follow(3.8, 0.0)                         # near the +x edge: recentred
    assert bev.origin[0] == pytest.approx(1.8)
    row, col = bev.cell_of(2.52, 0.02)
    assert bev.height[row, col] == pytest.approx(0.3)  # still at its world position
    assert bev.count.sum() == 1                         # the cell at x = 0.3 left the window


def test_disc_kernel_and_grid_from_mask():
    k = disc_kernel(0.2, 0.05)
    assert k.shape == (9, 9) and k[4, 0] == 1 and k[0, 0] == 0
    mask = np.zeros((20, 20), bool)
    mask[10, 10] = True
    g = grid_from_mask(mask, 0.05, (0.0, 0.0), inflation_radius=0.1)
    assert (g.data == OCCUPIED).sum() == 13 and (g.data == FREE).sum() == 400 - 13
