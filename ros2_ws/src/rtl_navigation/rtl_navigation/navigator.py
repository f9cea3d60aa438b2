"""The navigation core in one object (ROS-free): map, waypoints, cost map, planner.

The navigation node and the in-process loop both drive this: :meth:`Navigator.add_cloud` per
world-frame cloud (from ``rtl_sensing.cloud``), :meth:`Navigator.step` at the re-planning rate
with the estimated pose. Every outcome carries a ``status`` and a one-line ``reason`` to log.

Decisions per step, in order:

1. waypoints: advance if within reach; all reached -> ``done``: vx = 0, wz ramps to 0;
2. cost map to the current waypoint, marched only as far as the planner reads it from the robot
   (rebuilt when the obstacles or the goal changed, or the robot nears that band's edge); goal in an
   obstacle -> snapped (``goal_snapped``, logged) or ``unreachable``;
3. robot not connected to the goal -> ``unreachable``: stop and report (or skip the waypoint
   after ``waypoints.skip_unreachable_after_s``, if set);
4. no cloud fused for ``map.blind_after_s`` (after the first one) -> ``blind``: stop until clouds
   come back (the map alone does not show what the robot walks into);
5. plan: ``ok`` / ``escaping`` (robot inside an inflated obstacle) / ``blocked`` (stop).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from rtl_navigation.bev_map import BevMap, MapUpdate, OccupancyGridData
from rtl_navigation.costmap import CostMapBuilder, CostMapResult
from rtl_navigation.nav_config import NavigationConfig, load_navigation_config
from rtl_navigation.planner import PlanResult, SplinePlanner
from rtl_navigation.waypoints import Progress, WaypointManager


def _same_inputs(a: tuple | None, b: tuple) -> bool:
    """Two cost-map inputs ``(geometry, blocked mask, unknown mask or None)`` are equal."""
    if a is None or a[0] != b[0] or not np.array_equal(a[1], b[1]):
        return False
    if a[2] is None or b[2] is None:
        return a[2] is None and b[2] is None
    return bool(np.array_equal(a[2], b[2]))


@dataclass
class NavStep:
    plan: PlanResult
    progress: Progress
    costmap: CostMapResult | None
    status: str
    reason: str


class Navigator:
    def __init__(self, cfg: NavigationConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else load_navigation_config()
        self.map = BevMap(self.cfg.map)
        self.builder = CostMapBuilder(self.cfg.costmap)
        self.planner = SplinePlanner(self.cfg.planner)
        self.waypoints = WaypointManager(self.cfg.waypoints)
        self._cache_key: tuple | None = None
        self._cache_inputs: tuple | None = None       # (geometry, blocked, unknown) of the last build
        self._costmap: CostMapResult | None = None
        self.costmap_builds = 0
        self.last_cloud: float | None = None      # stamp of the newest fused cloud (s)

    def add_cloud(self, points_world: np.ndarray, stamp: float, now: float,
                  robot_xy: tuple[float, float] | None = None) -> MapUpdate:
        """Fuse a world-frame cloud (rolling window follows ``robot_xy`` when enabled)."""
        if robot_xy is not None:
            self.map.follow(*robot_xy)
        upd = self.map.update(points_world, stamp, now)
        if getattr(upd, "status", "ok") == "ok":
            self.last_cloud = stamp if self.last_cloud is None else max(self.last_cloud, stamp)
        return upd

    def blind(self, stamp: float) -> bool:
        """True once a cloud was fused and none since ``map.blind_after_s`` before ``stamp``."""
        limit = self.cfg.map.blind_after_s
        return limit > 0.0 and self.last_cloud is not None and stamp - self.last_cloud > limit + 1e-9

    def costmap_for(self, grid_fn: Callable[[], OccupancyGridData], goal: tuple[float, float],
                    key: tuple, near: tuple[float, float] | None = None) -> CostMapResult:
        """The cost map to ``goal``. ``key`` names the grid's version: an unchanged key reuses the
        last cost map at once; a new one reads ``grid_fn()`` and rebuilds (Fast Marching) only if
        what the build reads of it (:meth:`CostMapBuilder.inputs`: obstacles, and unknown cells when
        they are slowed down), its geometry or the goal changed. A new cloud that shows no new
        obstacle (the usual case, once an area is mapped) costs a comparison, not a rebuild.
        With the robot at ``near`` = (x, y) (m, odom) the map is marched only as far as the planner
        reads it from there (:attr:`CostMapResult.band`), and rebuilt also when the robot gets near
        that band's edge."""
        reach = None if near is None else (float(near[0]), float(near[1]), self.planner.horizon)
        covered = self._costmap is not None and self.builder.covers(self._costmap, reach)
        if self._cache_key == key and covered:
            return self._costmap
        grid = grid_fn()
        blocked, unknown = self.builder.inputs(grid)
        inputs = ((float(grid.resolution), tuple(grid.origin), goal), blocked, unknown)
        if not covered or not _same_inputs(self._cache_inputs, inputs):
            self._costmap = self.builder.build(grid, goal, reach)
            self._cache_inputs = inputs
            self.costmap_builds += 1
        elif self._costmap.stamp != grid.stamp:
            self._costmap = replace(self._costmap, stamp=grid.stamp)
        self._cache_key = key
        return self._costmap

    def step(self, stamp: float, pose: tuple[float, float, float],
             grid: OccupancyGridData | None = None) -> NavStep:
        """One re-planning cycle from ``pose`` = (x, y, yaw) (odom; m, rad) at ``stamp`` (s).

        ``grid`` overrides the navigator's own map (synthetic maps, tests); the cost map is
        cached on the grid object's identity, so pass a new object when it changes."""
        x, y, _ = pose
        progress = self.waypoints.update(x, y, stamp)
        if progress.done:
            plan = self.planner.stop(stamp, "done", str(progress), pose)
            return NavStep(plan, progress, self._costmap, "done", plan.reason)
        goal = progress.goal
        assert goal is not None
        if grid is None and self.blind(stamp):
            why = f"no point cloud fused for {stamp - self.last_cloud:.2f} s (> {self.cfg.map.blind_after_s:g} s): stopping"
            plan = self.planner.stop(stamp, "blind", why, pose)
            return NavStep(plan, progress, self._costmap, "blind", why)
        if grid is None:
            cm = self.costmap_for(self.map.occupancy, goal, ("own", self.map.updates, self.map.origin, goal), (x, y))
        else:
            ext = grid
            cm = self.costmap_for(lambda: ext, goal, ("ext", id(ext), ext.origin, goal), (x, y))
        reachable, dist = cm.reachable_from(x, y, self.cfg.costmap.robot_snap_radius) \
            if cm.goal_reachable_somewhere else (False, float("inf"))
        if not reachable:
            skipped = self.waypoints.set_reachable(False, stamp)
            why = cm.reason if not cm.goal_reachable_somewhere else \
                f"no path from ({x:.2f}, {y:.2f}) to goal ({goal[0]:.2f}, {goal[1]:.2f})"
            why += "; waypoint skipped" if skipped else "; stopping"
            plan = self.planner.stop(stamp, "unreachable", why, pose)
            return NavStep(plan, self.waypoints.progress(), cm, "unreachable", why)
        self.waypoints.set_reachable(True, stamp)
        plan = self.planner.plan(cm, pose, stamp)
        reason = plan.reason if cm.status == "ok" else f"{cm.reason}; {plan.reason}"
        status = plan.status if cm.status == "ok" or plan.status != "ok" else cm.status
        return NavStep(plan, progress, cm, status, reason)
