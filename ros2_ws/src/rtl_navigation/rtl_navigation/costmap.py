"""Fast Marching cost map to the current waypoint (ROS-free; scikit-fmm + OpenCV).

``cost = D + proximity`` per cell of an occupancy grid (-1 unknown, 0 free, 100 occupied,
already inflated by the robot's half width):

- ``D`` (m): geodesic distance to the goal through traversable cells, by Fast Marching from a
  circle of radius ``goal_radius`` around the goal (``skfmm.distance`` with the blocked cells
  masked, or ``skfmm.travel_time`` when unknown cells are slowed down). Cells the front cannot
  reach (enclosed, or blocked) are **unreachable**.
- proximity (m-equivalent): ``proximity_weight * max(0, 1 - d_obs / proximity_radius)^2`` with
  ``d_obs`` the distance to the nearest occupied cell (``cv2.distanceTransform``).
- occupied and unreachable cells get ``max(D) + obstacle_cost`` (finite, so the planner can still
  rank candidates that graze them, but any of them loses to a clear one).
- band: given the robot's position and how far the planner reads along a path (``near``), the front
  is marched only to the robot's distance + that reach + 2 ``band_margin`` (:attr:`CostMapResult.band`);
  cells farther out are unreachable for this map. Fast Marching accepts cells in increasing distance,
  so every cell inside the band has the value of a march over the whole grid, to the bit; ``max(D)``
  is then the band's. On the wild course this marched 27 % of the cells and saved 60 % of the
  marching time (session 21). The navigator rebuilds a band map when the robot's distance + reach
  comes within ``band_margin`` of its edge.

Unknown cells (``unknown_mode``): ``optimistic`` = free; ``pessimistic`` = traversable at
``unknown_speed`` (relative), i.e. ``1 / unknown_speed`` times the cost per metre; with
``unknown_speed = 0`` they are blocked like obstacles.

Goal handling (status strings for the log):

- ``ok``: goal cell traversable;
- ``goal_snapped``: the goal lies in an occupied (or blocked) cell and is moved to the nearest
  traversable cell within ``goal_snap_radius``; :attr:`CostMapResult.goal` is the moved goal;
- ``goal_in_obstacle``: no traversable cell within ``goal_snap_radius``: unreachable;
- ``goal_outside_map``: unreachable;
- ``unreachable``: the robot's cell (or, if the robot stands in an inflated zone, every
  cell within ``robot_snap_radius``) is not reached by the front. The planner stops and reports.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import skfmm

from rtl_navigation.bev_map import OCCUPIED, UNKNOWN, OccupancyGridData
from rtl_navigation.nav_config import CostMapConfig


def distance_near(distance: np.ndarray, origin: tuple[float, float], resolution: float, x: float, y: float,
                  snap_radius: float) -> float:
    """``distance`` at the cell of (x, y) (m, odom) if finite, else its smallest finite value within
    ``snap_radius`` (m) of that cell; inf if none."""
    r = int(math.floor((float(y) - origin[1]) / resolution))
    c = int(math.floor((float(x) - origin[0]) / resolution))
    ny, nx = distance.shape
    if 0 <= r < ny and 0 <= c < nx and math.isfinite(distance[r, c]):
        return float(distance[r, c])
    k = int(math.ceil(snap_radius / resolution))
    r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, ny), max(c - k, 0), min(c + k + 1, nx)
    if r0 >= r1 or c0 >= c1:
        return math.inf
    win = distance[r0:r1, c0:c1]
    rr, cc = np.mgrid[r0:r1, c0:c1]
    vals = np.where(((rr - r) ** 2 + (cc - c) ** 2 <= k * k) & np.isfinite(win), win, np.inf)
    return float(vals.min()) if vals.size else math.inf


@dataclass
class CostMapResult:
    """A cost map (``cost`` float32 (ny, nx)) and what the planner needs to read it."""

    cost: np.ndarray
    distance: np.ndarray          # FMM distance to the goal, m (inf where unreachable)
    blocked: np.ndarray           # bool: occupied (or blocked unknown) cells
    resolution: float
    origin: tuple[float, float]
    goal: tuple[float, float]     # the goal used (snapped when status == goal_snapped), m
    goal_requested: tuple[float, float]
    status: str                   # ok | goal_snapped | goal_in_obstacle | goal_outside_map
    reason: str
    high_cost: float              # the value given to blocked / unreachable cells
    stamp: float = 0.0
    band: float = math.inf        # distances were marched up to this (m-equivalent); inf beyond it

    @property
    def goal_reachable_somewhere(self) -> bool:
        return self.status in ("ok", "goal_snapped")

    def cell_of(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        col = np.floor((np.asarray(x, dtype=float) - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=float) - self.origin[1]) / self.resolution).astype(np.int64)
        return row, col

    def sample(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Cost at world points (nearest cell); ``high_cost`` outside the grid."""
        row, col = self.cell_of(x, y)
        ny, nx = self.cost.shape
        inside = (row >= 0) & (row < ny) & (col >= 0) & (col < nx)
        out = np.full(np.shape(row), self.high_cost, dtype=np.float64)
        out[inside] = self.cost[row[inside], col[inside]]
        return out

    def is_blocked(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """True where the point lies in a blocked cell or outside the grid."""
        row, col = self.cell_of(x, y)
        ny, nx = self.blocked.shape
        inside = (row >= 0) & (row < ny) & (col >= 0) & (col < nx)
        out = np.ones(np.shape(row), dtype=bool)
        out[inside] = self.blocked[row[inside], col[inside]]
        return out

    def reachable_from(self, x: float, y: float, snap_radius: float) -> tuple[bool, float]:
        """(reachable, distance to the goal m) from the robot at (x, y): its own cell, or when
        that is blocked / unreached the best cell within ``snap_radius``."""
        best = distance_near(self.distance, self.origin, self.resolution, x, y, snap_radius)
        return math.isfinite(best), best

    def to_occupancy_grid(self) -> OccupancyGridData:
        """For ``/nav/costmap``: 0..99 scaled cost of reachable cells, 100 blocked/unreachable; of a map
        marched only to its :attr:`band`, the cells it did not reach are -1 (beyond it, or unreachable)."""
        finite = np.isfinite(self.distance) & ~self.blocked
        data = np.full(self.cost.shape, 100, dtype=np.int8)
        if math.isfinite(self.band):
            data[~finite & ~self.blocked] = -1
        if finite.any():
            vals = self.cost[finite]
            lo, hi = float(vals.min()), float(vals.max())
            data[finite] = np.round(99.0 * (vals - lo) / max(hi - lo, 1e-9)).astype(np.int8)
        return OccupancyGridData(data, self.resolution, self.origin, self.stamp)


class CostMapBuilder:
    """Builds :class:`CostMapResult` from an occupancy grid and a goal (both in ``odom``)."""

    def __init__(self, cfg: CostMapConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else CostMapConfig()

    def inputs(self, grid: OccupancyGridData) -> tuple[np.ndarray, np.ndarray | None]:
        """What :meth:`build` reads of ``grid``'s cells: the blocked mask, and the unknown mask where
        unknown cells are slowed down (``pessimistic``; None when they count as free). Two grids with
        equal inputs, resolution and origin give the same cost map for the same goal."""
        c = self.cfg
        data = np.asarray(grid.data)
        unknown = data == UNKNOWN
        pessimistic = c.unknown_mode == "pessimistic"
        blocked = (data >= OCCUPIED) | (unknown & pessimistic & (c.unknown_speed <= 0.0))
        return blocked, (unknown if self._slows_unknown() else None)

    def _slows_unknown(self) -> bool:
        """Unknown cells are traversable but slowed down (``pessimistic`` with 0 < ``unknown_speed`` < 1)."""
        c = self.cfg
        return c.unknown_mode == "pessimistic" and 0.0 < c.unknown_speed < 1.0

    def build(self, grid: OccupancyGridData, goal_xy: tuple[float, float],
              near: tuple[float, float, float] | None = None) -> CostMapResult:
        """The cost map of ``grid`` to ``goal_xy`` (m, odom). With ``near = (x, y, reach_m)`` (the robot
        and how far along a path the planner reads the map, m) distances are marched only as far as the
        planner can read them from there (:attr:`CostMapResult.band`); without it, over the whole grid."""
        c = self.cfg
        res = float(grid.resolution)
        blocked, unknown = self.inputs(grid)
        ny, nx = blocked.shape
        goal_req = (float(goal_xy[0]), float(goal_xy[1]))
        gx, gy = goal_req
        status, reason = "ok", f"goal ({gx:.2f}, {gy:.2f})"

        # Distance to the nearest blocked cell (m): proximity term and goal snapping.
        free_u8 = (~blocked).astype(np.uint8)
        d_obs = (cv2.distanceTransform(free_u8, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * res
                 if blocked.any() else np.full((ny, nx), np.inf, np.float32))

        gc = int(math.floor((gx - grid.origin[0]) / res))
        gr = int(math.floor((gy - grid.origin[1]) / res))
        goal_ok = True
        if not (0 <= gr < ny and 0 <= gc < nx):
            status, goal_ok = "goal_outside_map", False
            reason = f"goal ({gx:.2f}, {gy:.2f}) outside the map: unreachable"
        elif blocked[gr, gc]:
            k = int(math.ceil(c.goal_snap_radius / res))
            r0, r1, c0, c1 = max(gr - k, 0), min(gr + k + 1, ny), max(gc - k, 0), min(gc + k + 1, nx)
            rr, cc = np.mgrid[r0:r1, c0:c1]
            d2 = ((rr - gr) ** 2 + (cc - gc) ** 2).astype(float)
            d2[blocked[r0:r1, c0:c1] | (d2 > k * k)] = np.inf
            if k > 0 and np.isfinite(d2).any():
                i = int(np.argmin(d2))
                gr, gc = int(rr.ravel()[i]), int(cc.ravel()[i])
                gx = grid.origin[0] + (gc + 0.5) * res
                gy = grid.origin[1] + (gr + 0.5) * res
                status = "goal_snapped"
                reason = (f"goal ({goal_req[0]:.2f}, {goal_req[1]:.2f}) inside an obstacle: moved "
                          f"{math.hypot(gx - goal_req[0], gy - goal_req[1]):.2f} m to ({gx:.2f}, {gy:.2f})")
            else:
                status, goal_ok = "goal_in_obstacle", False
                reason = (f"goal ({gx:.2f}, {gy:.2f}) inside an obstacle with no free cell within "
                          f"{c.goal_snap_radius} m: unreachable")

        band = math.inf
        if goal_ok:
            xs = grid.origin[0] + (np.arange(nx) + 0.5) * res
            ys = grid.origin[1] + (np.arange(ny) + 0.5) * res
            phi = np.hypot(xs[None, :] - gx, ys[:, None] - gy) - max(c.goal_radius, 0.75 * res)
            phi = np.ma.MaskedArray(phi, blocked)
            slowed = unknown is not None and bool((unknown & ~blocked).any())
            speed = np.where(unknown, c.unknown_speed, 1.0) if slowed else None
            try:
                distance, band = self._march_near(phi, speed, res, (gx, gy), tuple(grid.origin), near)
                distance[blocked] = np.inf
            except ValueError as err:   # no front to march from (e.g. the goal cell walled in)
                status = "goal_in_obstacle"
                reason = f"goal ({gx:.2f}, {gy:.2f}): fast marching failed ({err}): unreachable"
                distance, band = np.full((ny, nx), np.inf), math.inf
        else:
            distance = np.full((ny, nx), np.inf)

        finite = np.isfinite(distance)
        dmax = float(distance[finite].max()) if finite.any() else 0.0
        high = dmax + c.obstacle_cost
        prox = c.proximity_weight * np.clip(1.0 - d_obs / c.proximity_radius, 0.0, None) ** 2
        cost = np.where(finite, distance + prox, high).astype(np.float32)
        return CostMapResult(cost, distance, blocked, res, tuple(grid.origin), (gx, gy), goal_req, status, reason,
                             high, grid.stamp, band)

    @staticmethod
    def _march(phi: np.ma.MaskedArray, speed: np.ndarray | None, res: float, band: float) -> np.ndarray:
        """Fast Marching from ``phi``'s zero level: distances (or travel times through ``speed``) up to
        ``band`` (inf: the whole grid), inf where not reached."""
        narrow = 0.0 if math.isinf(band) else band
        dist = (skfmm.travel_time(phi, speed, dx=res, narrow=narrow) if speed is not None
                else skfmm.distance(phi, dx=res, narrow=narrow))
        return np.ma.filled(np.ma.maximum(dist, 0.0).astype(np.float64), np.inf)

    def reach(self, reach_m: float) -> float:
        """``reach_m`` of travel (m) in the cost map's unit: through slowed unknown cells a metre costs more."""
        return reach_m / (self.cfg.unknown_speed if self._slows_unknown() else 1.0)

    def covers(self, cm: CostMapResult, near: tuple[float, float, float] | None) -> bool:
        """Whether ``cm`` holds every distance the planner reads within ``near = (x, y, reach_m)``: the
        robot's distance (its cell or within ``robot_snap_radius``) plus the reach lies ``band_margin``
        inside the marched band (always, for a map marched over the whole grid)."""
        if math.isinf(cm.band):
            return True
        if near is None:
            return False
        d = distance_near(cm.distance, cm.origin, cm.resolution, near[0], near[1], self.cfg.robot_snap_radius)
        return d + self.reach(near[2]) + self.cfg.band_margin <= cm.band

    def _march_near(self, phi: np.ma.MaskedArray, speed: np.ndarray | None, res: float, goal: tuple[float, float],
                    origin: tuple[float, float], near: tuple[float, float, float] | None) -> tuple[np.ndarray, float]:
        """(distances, band): the whole grid without ``near`` (or with ``band_margin`` 0); else only up
        to the band the planner reads from ``near = (x, y, reach_m)``: the robot's distance + the reach
        + 2 ``band_margin``. Fast Marching accepts cells in increasing distance, so the cells inside
        the band get the values of a march over the whole grid, to the bit. The first march guesses the
        robot's distance as the straight line to the goal; when that was short, it marches again."""
        c = self.cfg
        if near is None or c.band_margin <= 0.0:
            return self._march(phi, speed, res, math.inf), math.inf
        x, y, reach_m = near
        extra = self.reach(reach_m) + 2.0 * c.band_margin
        band = math.hypot(x - goal[0], y - goal[1]) + extra
        for _ in range(2):
            distance = self._march(phi, speed, res, band)
            d = distance_near(distance, origin, res, x, y, c.robot_snap_radius)
            if not math.isfinite(d):
                break                                   # not reached within the band: march everything
            if d + extra - c.band_margin <= band:
                return distance, band
            band = d + extra
        return self._march(phi, speed, res, math.inf), math.inf
