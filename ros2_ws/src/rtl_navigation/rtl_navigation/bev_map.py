"""Rolling bird's-eye-view height grid and occupancy (ROS-free; numpy + OpenCV).

Grid: cell ``(i, j)`` (row i along y, column j along x) covers
``[x0 + j res, x0 + (j + 1) res) x [y0 + i res, y0 + (i + 1) res)`` in ``odom``; row 0 is the
lowest y, as in ``nav_msgs/OccupancyGrid`` (``data[i * width + j]``, origin = the corner of cell
(0, 0)). Each cell keeps the **highest** world z of the points that fell in it (max over all
fused clouds) and a point count; a cell with fewer than ``min_points_per_cell`` points is
**unknown**.

Occupancy (recomputed lazily after an update):

- **local ground** = the lowest known height in the square window of side ``ground_window``
  centred on the cell (a grey-scale erosion with ``cv2.erode``; unknown cells do not take
  part). Chosen over a percentile because it is one O(1)-per-pixel OpenCV call and the depth
  noise (mm) is far below the clearance; the window must be wider than the largest obstacle so
  that a window centred on an obstacle still reaches ground. Its bias on rough ground is the
  terrain's peak-to-trough within the window (a few cm for the wild world), below
  ``body_clearance``.
- **occupied** (raw) = known and ``height - local ground > body_clearance``;
- **inflated** = raw occupied grown by a disc of radius ``inflation_radius`` (``cv2.dilate``):
  the robot's centre must stay out of it. Inflation also covers unknown cells.
- output int8: -1 unknown, 0 free, 100 occupied (inflated).

Rolling: with ``follow_robot`` the window shifts by whole cells (:meth:`BevMap.follow`) to keep
the robot ``recenter_margin`` from its edges; cells leaving it are forgotten, new ones unknown.

Bad input: an empty cloud, one with no finite points, one whose stamp is older than
``max_age_s`` or later than ``now + future_tolerance_s``, or one with no point inside the window
is not fused: the map keeps its last state and :meth:`BevMap.update` says why.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from rtl_navigation.nav_config import MapConfig

FREE, OCCUPIED, UNKNOWN = 0, 100, -1
_BIG = np.float32(1e6)


@dataclass
class OccupancyGridData:
    """Content of a ``nav_msgs/OccupancyGrid``: ``data`` (height, width) int8, row 0 = lowest y."""

    data: np.ndarray
    resolution: float            # m / cell
    origin: tuple[float, float]  # (x, y) of the corner of cell (0, 0), odom, m
    stamp: float                 # s, of the newest fused cloud
    frame_id: str = "odom"

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    def cell_of(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) integer indices of world points (may fall outside the grid)."""
        col = np.floor((np.asarray(x, dtype=float) - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=float) - self.origin[1]) / self.resolution).astype(np.int64)
        return row, col

    def inside(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        return (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, Y) world coordinates of every cell centre, each (height, width)."""
        xs = self.origin[0] + (np.arange(self.width) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(self.height) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)


@dataclass
class MapUpdate:
    """Outcome of :meth:`BevMap.update`."""

    ok: bool
    status: str       # ok | empty | all_nan | stale | future | outside
    reason: str
    n_points: int = 0
    n_used: int = 0


def disc_kernel(radius_m: float, resolution: float) -> np.ndarray:
    """uint8 disc structuring element of the given radius (at least one cell)."""
    r = max(int(math.ceil(radius_m / resolution - 1e-9)), 0)
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return ((xx * xx + yy * yy) <= (radius_m / resolution) ** 2 + 1e-9).astype(np.uint8)


def inflate(occupied: np.ndarray, radius_m: float, resolution: float) -> np.ndarray:
    """Boolean mask grown by a disc of ``radius_m`` (cv2.dilate)."""
    if radius_m <= 0.0:
        return occupied.copy()
    return cv2.dilate(occupied.astype(np.uint8), disc_kernel(radius_m, resolution)).astype(bool)


class BevMap:
    """Rolling BEV height grid (``odom``). Feed world-frame points with :meth:`update`."""

    def __init__(self, cfg: MapConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else MapConfig()
        c = self.cfg
        self.resolution = float(c.resolution)
        self.nx = int(round((c.x_range[1] - c.x_range[0]) / self.resolution))
        self.ny = int(round((c.y_range[1] - c.y_range[0]) / self.resolution))
        self.origin = (float(c.x_range[0]), float(c.y_range[0]))
        w = max(int(round(c.ground_window / self.resolution)) | 1, 3)   # odd, >= 3 cells
        self._ground_kernel = np.ones((w, w), np.uint8)
        self._inflate_kernel = disc_kernel(c.inflation_radius, self.resolution)
        self.counts: dict[str, int] = {}
        self.clear()

    def clear(self) -> None:
        self.height = np.full((self.ny, self.nx), np.nan, dtype=np.float32)   # max z per cell, m
        self.count = np.zeros((self.ny, self.nx), dtype=np.int32)
        self.stamp = -math.inf
        self.updates = 0
        self._cache: dict[str, np.ndarray] | None = None

    # -- geometry ---------------------------------------------------------------------------
    def cell_of(self, x: np.ndarray | float, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        col = np.floor((np.asarray(x, dtype=float) - self.origin[0]) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=float) - self.origin[1]) / self.resolution).astype(np.int64)
        return row, col

    def follow(self, x: float, y: float) -> bool:
        """Rolling window: shift (whole cells) so (x, y) is ``recenter_margin`` inside; True if moved."""
        c = self.cfg
        if not c.follow_robot:
            return False
        sx = sy = 0
        ext_x, ext_y = self.nx * self.resolution, self.ny * self.resolution
        m_x, m_y = min(c.recenter_margin, ext_x / 2), min(c.recenter_margin, ext_y / 2)
        if x < self.origin[0] + m_x or x > self.origin[0] + ext_x - m_x:
            sx = int(round((x - ext_x / 2 - self.origin[0]) / self.resolution))
        if y < self.origin[1] + m_y or y > self.origin[1] + ext_y - m_y:
            sy = int(round((y - ext_y / 2 - self.origin[1]) / self.resolution))
        if sx == 0 and sy == 0:
            return False
        self.height = _shift(self.height, sy, sx, np.nan)
        self.count = _shift(self.count, sy, sx, 0)
        self.origin = (self.origin[0] + sx * self.resolution, self.origin[1] + sy * self.resolution)
        self._cache = None
        return True

    # -- fusion -----------------------------------------------------------------------------
    def _reject(self, status: str, reason: str, n: int = 0) -> MapUpdate:
        self.counts[status] = self.counts.get(status, 0) + 1
        return MapUpdate(False, status, reason + "; keeping the last map", n, 0)

    def update(self, points_world: np.ndarray, stamp: float, now: float) -> MapUpdate:
        """Fuse one world-frame cloud (N, 3) m, stamped ``stamp`` (s), at time ``now`` (s)."""
        c = self.cfg
        pts = np.asarray(points_world)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
            return self._reject("empty", f"cloud not fused: no points (shape {pts.shape})")
        if not (math.isfinite(stamp) and math.isfinite(now)) or now - stamp > c.max_age_s:
            return self._reject("stale", f"cloud not fused: {now - stamp:.3f} s old > max_age_s {c.max_age_s}",
                                len(pts))
        if stamp - now > c.future_tolerance_s:
            return self._reject("future", f"cloud not fused: stamped {stamp - now:.3f} s in the future", len(pts))
        finite = np.isfinite(pts).all(axis=1)
        if not finite.any():
            return self._reject("all_nan", f"cloud not fused: all {len(pts)} points non-finite", len(pts))
        p = pts[finite]
        row, col = self.cell_of(p[:, 0], p[:, 1])
        inside = (row >= 0) & (row < self.ny) & (col >= 0) & (col < self.nx)
        if not inside.any():
            return self._reject("outside", f"cloud not fused: all {len(p)} points outside the map window", len(pts))
        flat = row[inside] * self.nx + col[inside]
        z = p[inside, 2].astype(np.float32)
        h = self.height.reshape(-1)
        cnt = self.count.reshape(-1)
        fresh = np.full(h.shape, -np.inf, dtype=np.float32)
        np.maximum.at(fresh, flat, z)
        touched = np.isfinite(fresh)
        h[touched] = np.fmax(h[touched], fresh[touched])        # NaN (unknown) loses to any number
        np.add.at(cnt, flat, 1)
        self.stamp = max(self.stamp, float(stamp))
        self.updates += 1
        self._cache = None
        self.counts["ok"] = self.counts.get("ok", 0) + 1
        n_bad = int(len(pts) - finite.sum())
        note = f" ({n_bad} non-finite dropped)" if n_bad else ""
        n_used = int(inside.sum())
        return MapUpdate(True, "ok", f"fused {n_used} of {len(pts)} points{note}", len(pts), n_used)

    # -- occupancy --------------------------------------------------------------------------
    def _layers(self) -> dict[str, np.ndarray]:
        if self._cache is None:
            c = self.cfg
            known = self.count >= c.min_points_per_cell
            h = np.where(known, self.height, _BIG).astype(np.float32)
            ground = cv2.erode(h, self._ground_kernel, borderType=cv2.BORDER_REPLICATE)
            ground[ground >= _BIG / 2] = np.nan
            raw = known & ((self.height - ground) > c.body_clearance)
            inflated = (cv2.dilate(raw.astype(np.uint8), self._inflate_kernel).astype(bool)
                        if c.inflation_radius > 0 else raw)
            self._cache = {"known": known, "ground": ground, "occupied": raw, "inflated": inflated}
        return self._cache

    @property
    def known(self) -> np.ndarray:
        return self._layers()["known"]

    @property
    def ground(self) -> np.ndarray:
        """Local ground height (m) per cell; NaN where unknown."""
        return self._layers()["ground"]

    @property
    def occupied(self) -> np.ndarray:
        """Raw obstacle cells (before inflation), bool (ny, nx)."""
        return self._layers()["occupied"]

    @property
    def inflated(self) -> np.ndarray:
        """Obstacle cells grown by the inflation radius, bool (ny, nx)."""
        return self._layers()["inflated"]

    def occupancy(self) -> OccupancyGridData:
        """int8 grid: -1 unknown, 0 free, 100 occupied (inflated)."""
        layers = self._layers()
        data = np.full((self.ny, self.nx), UNKNOWN, dtype=np.int8)
        data[layers["known"]] = FREE
        data[layers["inflated"]] = OCCUPIED
        return OccupancyGridData(data, self.resolution, self.origin, self.stamp)


def _shift(a: np.ndarray, rows: int, cols: int, fill: float) -> np.ndarray:
    """``out[i, j] = a[i + rows, j + cols]`` (``fill`` where that falls outside)."""
    out = np.full_like(a, fill)
    ny, nx = a.shape
    src_r = slice(max(rows, 0), ny + min(rows, 0))
    dst_r = slice(max(-rows, 0), ny - max(rows, 0))
    src_c = slice(max(cols, 0), nx + min(cols, 0))
    dst_c = slice(max(-cols, 0), nx - max(cols, 0))
    if abs(rows) < ny and abs(cols) < nx:
        out[dst_r, dst_c] = a[src_r, src_c]
    return out


def grid_from_mask(occupied: np.ndarray, resolution: float, origin: tuple[float, float],
                   inflation_radius: float = 0.0, known: np.ndarray | None = None,
                   stamp: float = 0.0) -> OccupancyGridData:
    """An occupancy grid from a boolean obstacle mask (synthetic maps, tests): inflated by
    ``inflation_radius``; cells outside ``known`` (default: all known) are -1."""
    inflated = inflate(occupied, inflation_radius, resolution)
    data = np.full(occupied.shape, UNKNOWN, dtype=np.int8)
    data[np.ones(occupied.shape, bool) if known is None else known] = FREE
    data[inflated] = OCCUPIED
    return OccupancyGridData(data, resolution, origin, stamp)
