"""Ray-cast depth camera for a MuJoCo world (ROS-free: numpy + mujoco only).

The camera casts one ray per pixel from a MuJoCo *site* and returns a point cloud.

World contract (geom groups):

* group 0 -- obstacles, stones, planes: cast with :func:`mujoco.mj_multiRay` (group 0 only,
  static geoms included).  As with :func:`mujoco.mj_ray`, geoms whose rgba alpha is 0 are
  invisible.  A height field put in group 0 would also be seen, at mj_multiRay's (slow) speed.
* group 1 -- the robot itself: never seen.
* group 2 -- the terrain height field(s) (``mjGEOM_HFIELD``), intersected analytically in
  numpy because ``mj_multiRay`` is slow on large grids (other geom types in group 2 are not
  seen).  The default surface (``hfield_interp="triangles"``) is the one MuJoCo collides with
  and ray-casts against: every grid cell is split into two triangles along the diagonal from
  vertex (row r, col c) to (r+1, c+1); the hits agree with ``mj_ray`` to ~1e-5 m (no coarse
  march can miss a thin ridge: free space is skipped only where a conservative max / min
  bound proves it empty).  The option ``"bilinear"`` uses bilinear patches instead (a
  smoother, slightly different surface than the one MuJoCo simulates).  The base under the
  surface (down to ``-size[3]``) and its side walls are solid, as in MuJoCo; a camera inside
  that solid sees nothing.  The grid is read at construction: call
  :meth:`DepthCamera.refresh_hfield` after changing ``model.hfield_data``.  The geom's pose is
  read from ``data`` every frame.
* groups 3-5 are not seen.

Frames: the site follows MuJoCo's camera convention: it looks along its local -z, with +x
right and +y up.  Output points are in the **REP-103 optical frame** of that site: x right,
y down, z forward (the site frame turned 180 degrees about its x axis), ready to publish with
an optical ``frame_id``.  Pixel (row j, col i) looks along ((i - cx) / f, (j - cy) / f, 1) in
the optical frame, with cx = (W - 1) / 2, cy = (H - 1) / 2 and f = (W / 2) / tan(fov / 2)
(:attr:`DepthCamera.intrinsics`, square pixels).

Ranges: ``min_range`` / ``max_range`` bound the *depth* (optical z) of a return, as in a depth
image, not the slant range; rays with no hit in that band are dropped.  Gaussian depth noise
(``noise_std``, seeded, one draw per pixel and frame) is added after range gating, and moves a
point along its ray.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from rtl_common.config import from_dict, spec

OBSTACLE_GROUP = 0
ROBOT_GROUP = 1
TERRAIN_GROUP = 2

# Rotation taking optical-frame vectors (x right, y down, z fwd) to the MuJoCo camera/site
# frame (x right, y up, looking along -z).  It is its own inverse.
_OPT_TO_SITE = np.array([1.0, -1.0, -1.0])


@dataclass
class DepthCameraConfig:
    """Depth camera parameters (see the module docstring for frames and range semantics)."""

    width: int = spec(64, ge=1, le=2048, doc="image width, pixels (rays per row)")
    height: int = spec(48, ge=1, le=2048, doc="image height, pixels (rays per column)")
    fov_deg: float = spec(90.0, gt=1.0, lt=170.0, doc="horizontal field of view, degrees")
    min_range: float = spec(0.1, ge=0.0, le=100.0, doc="nearest depth returned, m")
    max_range: float = spec(10.0, gt=0.0, le=1000.0, doc="farthest depth returned, m")
    noise_std: float = spec(0.005, ge=0.0, le=1.0, doc="std of Gaussian depth noise, m")
    rate_hz: float = spec(10.0, gt=0.0, le=200.0, doc="frame rate, Hz")
    hfield_interp: str = spec("triangles", choices=("triangles", "bilinear"),
                              doc="height field surface: MuJoCo's triangles, or bilinear patches")

    def validate(self) -> None:
        if self.min_range >= self.max_range:
            raise ValueError(f"min_range ({self.min_range}) must be < max_range ({self.max_range})")


def _checked(cfg: DepthCameraConfig) -> DepthCameraConfig:
    """Run the config's bounds and cross-field checks (also for directly constructed configs)."""
    return from_dict(type(cfg), dataclasses.asdict(cfg), source=type(cfg).__name__)


def _window_extreme(elev: np.ndarray, radius: int, fn: Any) -> np.ndarray:
    """Per cell (r, c): ``fn`` (np.maximum / np.minimum) of the vertices in rows and columns
    r - radius .. r + radius + 1 and c - radius .. c + radius + 1 (clipped to the grid)."""
    pad = np.pad(elev, radius, mode="edge")            # edge copies change neither max nor min
    size = 2 * radius + 2
    rows = pad.shape[0] - size + 1
    acc = pad[:rows].copy()
    for k in range(1, size):
        fn(acc, pad[k:k + rows], out=acc)
    cols = acc.shape[1] - size + 1
    out = acc[:, :cols].copy()
    for k in range(1, size):
        fn(out, acc[:, k:k + cols], out=out)
    return out                                          # (nrow - 1, ncol - 1)


class _HeightField:
    """Exact ray intersection with one MuJoCo height field geom, vectorised in numpy.

    Each ray is clipped to the solid's bounding box and cut into segments spanning
    ``seg_cells`` grid cells horizontally.  A segment is *free* when it runs above the highest
    vertex, and *solid* when it runs below the lowest vertex, of the grid window it can reach
    from its midpoint (max / min tables built once); the first solid segment bounds the hit.
    The *candidate* segments before it are then examined exactly, nearest first: along a ray,
    the gap to the surface is linear between the crossings of grid lines and cell diagonals, so
    the gap is evaluated at those crossings and its first sign change is interpolated linearly
    (exact for MuJoCo's triangles; for bilinear patches the gap is quadratic there, and a few
    regula falsi steps finish the job).  The per-sample arithmetic runs in float32 (~1e-5 m).
    """

    _EPS = 1e-4                                            # m, margin of the free / solid tests
    _TOUCH = 1e-6                                          # m, a gap this small counts as a hit

    def __init__(self, model: mujoco.MjModel, geom_id: int, interp: str, seg_cells: int = 4) -> None:
        if seg_cells < 1:
            raise ValueError(f"seg_cells must be >= 1 (got {seg_cells})")
        self.geom_id = geom_id
        self.hfield_id = int(model.geom_dataid[geom_id])
        self.bilinear = interp == "bilinear"
        self.seg_cells = int(seg_cells)
        self.refresh(model)

    def refresh(self, model: mujoco.MjModel) -> None:
        """(Re-)read the elevation grid and rebuild the lookup tables."""
        h = self.hfield_id
        nrow, ncol = int(model.hfield_nrow[h]), int(model.hfield_ncol[h])
        if nrow < 2 or ncol < 2:
            raise ValueError(f"height field {h} must be at least 2x2 (got {nrow}x{ncol})")
        rx, ry, ztop, zbot = (float(v) for v in model.hfield_size[h])
        adr = int(model.hfield_adr[h])
        elev = np.asarray(model.hfield_data[adr:adr + nrow * ncol], dtype=np.float64)
        elev = elev.reshape(nrow, ncol) * ztop            # metres above the geom frame, row = y
        self.nrow, self.ncol, self.rx, self.ry, self.zbot = nrow, ncol, rx, ry, zbot
        self.cx, self.cy = 2.0 * rx / (ncol - 1), 2.0 * ry / (nrow - 1)
        self.zmin, self.zmax = float(elev.min()), float(elev.max())
        # A segment seg_cells * (smaller cell size) long reaches at most seg_cells / 2 cells
        # along x and along y from its midpoint.
        self.seg_len = self.seg_cells * min(self.cx, self.cy)
        radius = math.ceil(self.seg_cells / 2)
        bounds = np.stack([_window_extreme(elev, radius, np.maximum),
                           _window_extreme(elev, radius, np.minimum)], axis=-1)
        # (max, min) float32 pairs, gathered as one 8-byte item per cell.
        self.bounds = np.ascontiguousarray(bounds.reshape(-1, 2), dtype=np.float32).view(np.int64).ravel()
        # Per-cell patch coefficients: h = a + b fx + c fy + d g(fx, fy), with g = min (MuJoCo's
        # two triangles split along the (r,c)-(r+1,c+1) diagonal) or g = fx*fy (bilinear),
        # gathered as one 16-byte item per cell.
        h00, h01 = elev[:-1, :-1], elev[:-1, 1:]
        h10, h11 = elev[1:, :-1], elev[1:, 1:]
        coef = np.stack([h00, h01 - h00, h10 - h00, h11 - h01 - h10 + h00], axis=-1)
        self.coef = np.ascontiguousarray(coef.reshape(-1, 4), dtype=np.float32).view(np.complex128).ravel()

    def _cell(self, gx: np.ndarray, gy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell index and in-cell fractions of grid points (float32 arrays, inside the grid)."""
        fl_x = np.floor(gx)                               # rounding can put gx a hair outside
        np.maximum(fl_x, 0, out=fl_x)
        np.minimum(fl_x, self.ncol - 2, out=fl_x)
        fl_y = np.floor(gy)
        np.maximum(fl_y, 0, out=fl_y)
        np.minimum(fl_y, self.nrow - 2, out=fl_y)
        fx = gx - fl_x
        fy = gy - fl_y
        fl_y *= self.ncol - 1
        fl_y += fl_x
        return fl_y.astype(np.intp), fx, fy

    def _gap(self, gx: np.ndarray, gy: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Height of ray points above the surface (grid coords gx, gy; z in metres; float32)."""
        cell, fx, fy = self._cell(gx, gy)
        c = np.take(self.coef, cell).view(np.float32).reshape(gx.shape + (4,))
        g = fx * fy if self.bilinear else np.minimum(fx, fy)
        gap = z - c[..., 0]
        gap -= fx * c[..., 1]
        gap -= fy * c[..., 2]
        gap -= g * c[..., 3]
        return gap

    def intersect(self, data: mujoco.MjData, origin: np.ndarray, dirs: np.ndarray,
                  tmax: np.ndarray) -> np.ndarray:
        """Distance along each unit world ray to the surface (inf where none before tmax)."""
        n = dirs.shape[0]
        out = np.full(n, np.inf)
        rot = data.geom_xmat[self.geom_id].reshape(3, 3)
        o = rot.T @ (origin - data.geom_xpos[self.geom_id])
        d = dirs @ rot                                    # rows: rot.T @ dir
        # Grid coordinates: gx in [0, ncol-1], gy in [0, nrow-1]; z and t stay metric.
        gox, goy, oz = float((o[0] + self.rx) / self.cx), float((o[1] + self.ry) / self.cy), float(o[2])
        gdx, gdy, dz = d[:, 0] / self.cx, d[:, 1] / self.cy, d[:, 2]

        # Clip each ray to the solid's bounding box (slab test, float64).
        tn = np.zeros(n)
        tf = np.array(tmax, dtype=np.float64, copy=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            for oc, dc, lo, hi in ((gox, gdx, 0.0, self.ncol - 1.0), (goy, gdy, 0.0, self.nrow - 1.0),
                                   (oz, dz, -self.zbot, self.zmax)):
                dc = np.where(np.abs(dc) < 1e-12, 1e-12, dc)
                t1, t2 = (lo - oc) / dc, (hi - oc) / dc
                np.maximum(tn, np.minimum(t1, t2), out=tn)
                np.minimum(tf, np.maximum(t1, t2), out=tf)
            # Below the lowest vertex the ray is inside the solid: the hit comes no later (stop a
            # little below it, so that a hit on a flat bottom shows as a sign change).
            down = dz < -1e-12
            t_low = np.where(down, (self.zmin - 1e-3 - oz) / np.where(down, dz, -1.0), np.inf)
        np.minimum(tf, np.maximum(t_low, tn), out=tf)
        live = np.flatnonzero(tn <= tf)
        if live.size == 0:
            return out
        f32 = np.float32
        tn, tf = tn[live].astype(f32), tf[live].astype(f32)
        gdx, gdy, dz = gdx[live].astype(f32), gdy[live].astype(f32), dz[live].astype(f32)

        # Cull: all segments of all rays, flat, ray-major, nearest first.  A segment spans
        # seg_cells (smaller) cell sizes horizontally: steep rays get longer segments.
        horiz = np.sqrt(d[live, 0] ** 2 + d[live, 1] ** 2).astype(f32)
        seg = f32(self.seg_len) / np.maximum(horiz, f32(0.05))
        nseg = np.maximum(1, np.ceil((tf - tn) / seg).astype(np.int64))
        offs = np.cumsum(nseg) - nseg
        ray = np.repeat(np.arange(live.size), nseg)
        j = np.arange(ray.size) - np.repeat(offs, nseg)
        seg_r = np.repeat(seg, nseg)
        ta = np.repeat(tn, nseg) + j.astype(f32) * seg_r
        tb = np.minimum(ta + seg_r, np.repeat(tf, nseg))
        mid = (ta + tb) * f32(0.5)
        zc = oz + mid * np.repeat(dz, nseg)
        reach = (tb - ta) * f32(0.5) * np.repeat(np.abs(dz), nseg)
        cell, _, _ = self._cell(gox + mid * np.repeat(gdx, nseg), goy + mid * np.repeat(gdy, nseg))
        bnd = np.take(self.bounds, cell).view(f32).reshape(-1, 2)
        solid = zc + reach < bnd[:, 1] - f32(self._EPS)
        t_solid = np.minimum.reduceat(np.where(solid, ta, f32(np.inf)), offs)   # the hit is no later
        cand = (zc - reach <= bnd[:, 0] + f32(self._EPS)) & (ta < t_solid[ray])
        keep = np.flatnonzero(cand)
        ray, ta, tb = ray[keep], ta[keep], tb[keep]

        # Exact passes over candidate segments, nearest first: ranks 0, 1, then all others.
        rank = np.arange(ray.size) - np.searchsorted(ray, ray)
        t_hit = np.full(live.size, np.inf, dtype=f32)
        for lo, hi in ((0, 1), (1, 2), (2, None)):
            pick = np.flatnonzero(rank == lo) if hi == lo + 1 else np.flatnonzero(rank >= lo)
            pick = pick[np.isinf(t_hit[ray[pick]])]
            if pick.size == 0:
                break
            r = ray[pick]
            th = self._exact(ta[pick], tb[pick], gox, goy, oz, gdx[r], gdy[r], dz[r])
            hit = np.flatnonzero(np.isfinite(th))
            rh = r[hit]
            first = np.ones(rh.size, dtype=bool)          # nearest hit segment of each ray
            first[1:] = rh[1:] != rh[:-1]
            t_hit[rh[first]] = th[hit[first]]
        # No crossing before a solid segment: the ray entered the solid there (through a wall).
        out[live] = np.where(np.isfinite(t_hit), t_hit, t_solid)
        return out

    def _exact(self, ta: np.ndarray, tb: np.ndarray, gox: float, goy: float, oz: float,
               gdx: np.ndarray, gdy: np.ndarray, dz: np.ndarray) -> np.ndarray:
        """First surface crossing on each ray piece [ta, tb] (inf where none), float32."""
        f32 = np.float32
        # Grid lines x = k, y = k and cell diagonals x - y = k crossed by the pieces: per family
        # the first k above the lower end, and as many as the longest piece crosses.
        families = []
        for o0, s in ((gox, gdx), (goy, gdy), (gox - goy, gdx - gdy)):
            va, vb = o0 + ta * s, o0 + tb * s
            k0 = np.floor(np.minimum(va, vb))
            count = int((np.floor(np.maximum(va, vb)) - k0).max(initial=0.0))
            if count > 0:
                families.append((o0, s, k0, count))
        t = np.empty((ta.size, 2 + sum(f[3] for f in families)), dtype=f32)
        t[:, 0] = ta
        t[:, 1] = tb
        col = 2
        with np.errstate(over="ignore"):
            for o0, s, k0, count in families:
                k0 += f32(1.0 - o0)
                inv = f32(1.0) / np.where(np.abs(s) < 1e-9, f32(1e-9), s)   # huge t: clipped below
                blk = t[:, col:col + count]
                np.add(k0[:, None], np.arange(count, dtype=f32), out=blk)
                blk *= inv[:, None]
                col += count
        np.maximum(t, ta[:, None], out=t)
        np.minimum(t, tb[:, None], out=t)
        t.sort(axis=1)
        gap = self._gap(gox + t * gdx[:, None], goy + t * gdy[:, None], oz + t * dz[:, None])
        below = gap <= f32(self._TOUCH)
        k = below.argmax(axis=1)
        rows = np.arange(t.shape[0])
        kp = np.maximum(k - 1, 0)
        g0, g1 = gap[rows, kp], gap[rows, k]
        t0, t1 = t[rows, kp], t[rows, k]
        th = self._interpolate(t0, t1, g0, g1, k > 0)
        if self.bilinear:
            # Between two events the gap is quadratic (one cell): a few regula falsi steps.
            for _ in range(3):
                gm = self._gap(gox + th * gdx, goy + th * gdy, oz + th * dz)
                above = gm > 0.0
                t0, g0 = np.where(above, th, t0), np.where(above, gm, g0)
                t1, g1 = np.where(above, t1, th), np.where(above, g1, gm)
                th = self._interpolate(t0, t1, g0, g1, k > 0)
        return np.where(below[rows, k], th, f32(np.inf))

    @staticmethod
    def _interpolate(t0: np.ndarray, t1: np.ndarray, g0: np.ndarray, g1: np.ndarray,
                     bracket: np.ndarray) -> np.ndarray:
        """Zero of the line through (t0, g0) and (t1, g1); t1 where there is no bracket."""
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(bracket & (g0 - g1 > 0.0), g0 / (g0 - g1), np.float32(1.0))
        return t0 + np.clip(frac, 0.0, 1.0) * (t1 - t0)


class DepthCamera:
    """Ray-cast depth camera at MuJoCo site ``site_name`` (see the module docstring).

    ``capture(data)`` returns an (N, 3) float32 array of points in the camera's REP-103 optical
    frame (x right, y down, z forward), one per ray whose depth lies in
    [``min_range``, ``max_range``], in image order (row-major, top row first).  ``data`` must
    have up-to-date kinematics (after ``mj_forward`` / ``mj_step``).  Ray directions are
    computed once, here.  ``hfield_seg_cells`` tunes the height-field culling (speed only).
    Not thread-safe (reuses buffers); use one instance per thread.
    """

    def __init__(self, model: mujoco.MjModel, cfg: DepthCameraConfig | None = None,
                 site_name: str = "depth_camera", seed: int = 0, *, hfield_seg_cells: int = 4) -> None:
        self.model = model
        self.cfg = _checked(cfg if cfg is not None else DepthCameraConfig())
        self.site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site_name)
        if self.site_id < 0:
            raise ValueError(f"no site named {site_name!r} in the model")
        self.site_name = site_name
        self._rng = np.random.default_rng(seed)

        w, h = self.cfg.width, self.cfg.height
        self.focal = (w / 2.0) / math.tan(math.radians(self.cfg.fov_deg) / 2.0)
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        jj, ii = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
        # Optical-frame rays scaled to unit depth (z = 1): point = depth * ray.
        self.rays_optical = np.stack([(ii.ravel() - cx) / self.focal, (jj.ravel() - cy) / self.focal,
                                      np.ones(w * h)], axis=1)
        norms = np.linalg.norm(self.rays_optical, axis=1)
        self._cos = 1.0 / norms                            # depth per unit of range
        self._dirs_site = self.rays_optical * _OPT_TO_SITE / norms[:, None]   # unit, site frame
        self._range_cut = self.cfg.max_range * norms       # range at max depth, per ray
        self._cutoff = float(self._range_cut.max())

        groups = model.geom_group
        types = model.geom_type
        self._use_multiray = bool(np.any(groups == OBSTACLE_GROUP))
        self._geomgroup = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self._geomgroup[OBSTACLE_GROUP] = 1
        self._hfields = [_HeightField(model, int(g), self.cfg.hfield_interp, hfield_seg_cells)
                         for g in np.flatnonzero((groups == TERRAIN_GROUP) & (types == mujoco.mjtGeom.mjGEOM_HFIELD))]
        self._geomid = np.zeros(w * h, dtype=np.int32)
        self._dist = np.zeros(w * h, dtype=np.float64)

    # -- properties --------------------------------------------------------------------------
    @property
    def n_rays(self) -> int:
        return self.cfg.width * self.cfg.height

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) in pixels, pixel centres at integer coordinates (CameraInfo K)."""
        return self.focal, self.focal, (self.cfg.width - 1) / 2.0, (self.cfg.height - 1) / 2.0

    def refresh_hfield(self) -> None:
        """Re-read the height field grid(s) after ``model.hfield_data`` changed."""
        for hf in self._hfields:
            hf.refresh(self.model)

    # -- casting -----------------------------------------------------------------------------
    def ranges(self, data: mujoco.MjData, *, multiray: bool = True, hfield: bool = True) -> np.ndarray:
        """Noise-free distance along each unit ray to the nearest hit (inf: none in range)."""
        origin = np.array(data.site_xpos[self.site_id])
        rot = data.site_xmat[self.site_id].reshape(3, 3)
        dirs = self._dirs_site @ rot.T                   # world-frame unit rays
        rng = np.full(self.n_rays, np.inf)
        if self._use_multiray and multiray:
            # Group 0 only (robot = group 1, terrain = group 2 done below); static geoms included.
            mujoco.mj_multiRay(self.model, data, origin, dirs.ravel(), self._geomgroup, 1, -1,
                               self._geomid, self._dist, None, self.n_rays, self._cutoff)
            rng = np.where((self._geomid >= 0) & (self._dist <= self._range_cut), self._dist, np.inf)
        if hfield:
            for hf in self._hfields:
                np.minimum(rng, hf.intersect(data, origin, dirs, self._range_cut), out=rng)
        return rng

    def depth(self, data: mujoco.MjData) -> np.ndarray:
        """Per-ray depth (optical z, noise added), NaN where there is no return in range."""
        z = self.ranges(data) * self._cos
        z[(z < self.cfg.min_range) | (z > self.cfg.max_range)] = np.nan
        if self.cfg.noise_std > 0.0:
            z += self._rng.standard_normal(z.size) * self.cfg.noise_std   # one draw per pixel
        return z

    def depth_image(self, data: mujoco.MjData) -> np.ndarray:
        """(height, width) float32 depth image in metres, NaN for no return."""
        return self.depth(data).astype(np.float32).reshape(self.cfg.height, self.cfg.width)

    def capture(self, data: mujoco.MjData) -> np.ndarray:
        """(N, 3) float32 points in the REP-103 optical frame (x right, y down, z forward)."""
        z = self.depth(data)
        keep = np.isfinite(z)
        return (self.rays_optical[keep] * z[keep, None]).astype(np.float32)

    def capture_world(self, data: mujoco.MjData) -> np.ndarray:
        """(N, 3) float64 points of :meth:`capture` expressed in the world frame."""
        pts = self.capture(data).astype(np.float64) * _OPT_TO_SITE
        rot = data.site_xmat[self.site_id].reshape(3, 3)
        return pts @ rot.T + data.site_xpos[self.site_id]


def bench_depth_camera(model: mujoco.MjModel, data: mujoco.MjData, cfg: DepthCameraConfig | None = None,
                       n: int = 50, site_name: str = "depth_camera") -> dict[str, Any]:
    """Time ``n`` frames (ms per frame, one thread) of the camera and of the alternative.

    Runs ``mj_forward`` on ``data`` first.  Keys: ``mean_ms`` / ``p99_ms`` for
    :meth:`DepthCamera.capture`; ``multiray_ms`` and ``hfield_ms`` (means of the two parts);
    ``multiray_all_mean_ms`` / ``multiray_all_p99_ms`` for a single ``mj_multiRay`` over groups
    0 and 2 (height field included) in the same run; ``max_abs_diff_m`` / ``mismatch_rays``
    comparing the two ways' noise-free ranges; ``n_rays``; ``n_points`` of one frame.
    """
    cam = DepthCamera(model, cfg, site_name=site_name)
    mujoco.mj_forward(model, data)

    def timed(fn) -> np.ndarray:
        fn()                                              # warm-up
        ts = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            fn()
            ts[i] = time.perf_counter() - t0
        return ts * 1e3

    frame = timed(lambda: cam.capture(data))
    part_mr = timed(lambda: cam.ranges(data, hfield=False))
    part_hf = timed(lambda: cam.ranges(data, multiray=False))

    groups = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
    groups[[OBSTACLE_GROUP, TERRAIN_GROUP]] = 1
    geomid = np.zeros(cam.n_rays, dtype=np.int32)
    dist = np.zeros(cam.n_rays)
    origin = np.array(data.site_xpos[cam.site_id])
    dirs = cam._dirs_site @ data.site_xmat[cam.site_id].reshape(3, 3).T

    def all_multiray() -> None:
        mujoco.mj_multiRay(model, data, origin, dirs.ravel(), groups, 1, -1, geomid, dist, None,
                           cam.n_rays, cam._cutoff)

    ref = timed(all_multiray)
    ref_rng = np.where((geomid >= 0) & (dist <= cam._range_cut), dist, np.inf)
    ours = cam.ranges(data)
    both = np.isfinite(ref_rng) & np.isfinite(ours)
    return {
        "n_rays": cam.n_rays,
        "n_points": int(cam.capture(data).shape[0]),
        "mean_ms": float(frame.mean()), "p99_ms": float(np.percentile(frame, 99)),
        "multiray_ms": float(part_mr.mean()), "hfield_ms": float(part_hf.mean()),
        "multiray_all_mean_ms": float(ref.mean()), "multiray_all_p99_ms": float(np.percentile(ref, 99)),
        "max_abs_diff_m": float(np.abs(ref_rng[both] - ours[both]).max()) if both.any() else 0.0,
        "mismatch_rays": int(np.count_nonzero(np.isfinite(ref_rng) != np.isfinite(ours))),
    }
