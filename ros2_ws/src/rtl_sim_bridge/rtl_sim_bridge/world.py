"""Procedural worlds (flat, wild course) from a YAML file and a seed (no ROS imports).

Frames and units: world frame ENU-like (x along the course, y left, z up), metres, kg, N, s.
The robot starts at the origin facing +x; the course runs through ``waypoints``.

Content of a world (each part switched off by count 0 / ``enabled: false``):

- terrain: one ``<hfield name="terrain">`` (geom ``terrain``, group 2) over ``terrain.x_range`` x
  ``terrain.y_range`` at ``terrain.resolution``; smooth value noise plus a cobblestone patch;
  exactly flat (z = 0) for x < ``terrain.flat_x`` and within ``start.flat_radius`` of the origin.
  There is no plane under a height field: outside the grid there is no ground. With the terrain
  disabled the ground is a plane ``floor`` (group 0) at z = 0.
- height-field data: written into the MJCF ``elevation`` attribute (the model is self-contained),
  rounded to 0.1 mm; :attr:`HField.elevation` holds those same values in metres (world z).
  MuJoCo normalises the data to [0, 1]; the geom sits at z = min and ``size[2]`` = max - min, so
  ``geom_z + model.hfield_data * size[2]`` reproduces :attr:`HField.elevation` (row 0 = lowest y;
  MuJoCo's XML attribute lists the highest-y row first, which is handled here).
- static obstacles in group 0: rocks (ellipsoids/boxes) and trees (cylinders), all at least
  ``obstacles.path_clearance`` (footprint to segment, horizontal) away from the straight segments
  origin -> waypoint 1 -> ... -> last waypoint; a fraction is placed within
  ``obstacles.near_path_distance`` of the path.
- movable stones (free bodies, boxes/ellipsoids, group 0), mass from ``stones.mass``, placed 2 mm
  above the ground. With ``stones.sleep`` they start asleep (MuJoCo body sleeping: no dynamics
  until an awake body touches them; they fall asleep again at rest), which keeps a world with
  stones nearly as cheap to step as one without; ``Obstacle.pos`` is then exact until disturbed.
  ``mj_forward`` wakes every body: the stones then drop the 2 mm, settle (moving up to ~2 cm) and
  sleep again within ~0.5 s.
- icy patches: thin axis-aligned boxes (group 0), top flush with the ground, friction
  ``icy_patches.friction`` and priority ``ICE_PRIORITY`` (2, above the feet's 1, so the ice's
  friction, condim and solref are used for foot contacts). The terrain under an icy patch is
  levelled and recessed by the ice thickness.
- pushes: a schedule of external forces for the simulator to apply to the base (not in the MJCF).

Collision bits: every world geom has contype/conaffinity ``WORLD_CONTYPE``/``WORLD_CONAFFINITY``
(see :mod:`rtl_sim_bridge.go2_model`). The robot is the first body of the worldbody, so its qpos is
``qpos[0:19]`` (stones follow, 7 each); keyframe ``start`` holds the start state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rtl_common.config import ConfigError, load_yaml, spec

from . import go2_model
from .go2_model import WORLD_CONAFFINITY, WORLD_CONTYPE, Go2Config, fmt

WORLDS_DIR = Path(__file__).resolve().parent / "config" / "worlds"
TERRAIN_GEOM_GROUP = 2
WORLD_GEOM_GROUP = 0
ICE_PRIORITY = 2
_WORLD_BITS = f'contype="{WORLD_CONTYPE}" conaffinity="{WORLD_CONAFFINITY}"'
_ELEVATION_DECIMALS = 4  # 0.1 mm
_MAX_TRIES = 2000

_XY = dict(ge=-100.0, le=100.0, length=2)


def _check_ranges(obj: Any, *names: str) -> None:
    """Raise ValueError unless each named [low, high] field has low <= high."""
    for name in names:
        lo, hi = getattr(obj, name)
        if lo > hi:
            raise ValueError(f"{name}: must be [low, high] with low <= high (got [{lo}, {hi}])")


# ----------------------------------------------------------------------------- configuration
@dataclass
class RoughConfig:
    amplitude: float = spec(0.025, ge=0.0, le=0.2, doc="peak |height| of the noise, m")
    wavelength: float = spec(0.8, ge=0.1, le=20.0, doc="lattice spacing of the first octave, m")
    octaves: int = spec(2, ge=1, le=6)
    persistence: float = spec(0.5, ge=0.0, le=1.0, doc="amplitude ratio between octaves")


@dataclass
class CobbleConfig:
    enabled: bool = False
    x_range: list[float] = spec([4.0, 6.5], **_XY, doc="patch extent, m")
    y_range: list[float] = spec([-2.0, 1.5], **_XY, doc="patch extent, m")
    spacing: float = spec(0.2, ge=0.05, le=2.0, doc="grid spacing of the cobbles, m")
    jitter: float = spec(0.03, ge=0.0, le=0.5, doc="random offset of each cobble, m")
    radius: list[float] = spec([0.07, 0.1], gt=0.0, le=1.0, length=2, doc="m")
    height: list[float] = spec([0.015, 0.04], ge=0.0, le=0.3, length=2, doc="m")

    def validate(self) -> None:
        _check_ranges(self, "x_range", "y_range", "radius", "height")


@dataclass
class TerrainConfig:
    enabled: bool = False
    x_range: list[float] = spec([-2.0, 15.0], **_XY, doc="height-field extent, m")
    y_range: list[float] = spec([-4.0, 4.0], **_XY, doc="height-field extent, m")
    resolution: float = spec(0.05, ge=0.01, le=1.0, doc="grid spacing, m")
    base_thickness: float = spec(0.1, gt=0.0, le=5.0, doc="solid below the lowest point, m")
    flat_x: float = spec(1.5, ge=-100.0, le=100.0, doc="ground is flat (z = 0) for x below this, m")
    ramp: float = spec(0.5, ge=0.0, le=10.0, doc="blend from flat to rough after flat_x, m")
    friction: float = spec(1.0, ge=0.0, le=5.0, doc="ground friction (feet use their own)")
    rough: RoughConfig = field(default_factory=RoughConfig)
    cobblestones: CobbleConfig = field(default_factory=CobbleConfig)

    def validate(self) -> None:
        _check_ranges(self, "x_range", "y_range")
        if self.x_range[1] - self.x_range[0] < 2 * self.resolution or \
                self.y_range[1] - self.y_range[0] < 2 * self.resolution:
            raise ValueError("x_range/y_range: must span at least two cells")


@dataclass
class StartConfig:
    flat_radius: float = spec(0.8, ge=0.0, le=10.0, doc="flat and free around the origin, m")
    drop: float = spec(0.005, ge=0.0, le=0.5, doc="start height above the standing height, m")


@dataclass
class RockConfig:
    count: int = spec(0, ge=0, le=200)
    radius: list[float] = spec([0.15, 0.3], gt=0.0, le=3.0, length=2, doc="horizontal semi-axes, m")
    height: list[float] = spec([0.15, 0.4], gt=0.0, le=3.0, length=2, doc="height above ground, m")
    box_fraction: float = spec(0.3, ge=0.0, le=1.0, doc="share of boxes (rest ellipsoids)")

    def validate(self) -> None:
        _check_ranges(self, "radius", "height")


@dataclass
class TreeConfig:
    count: int = spec(0, ge=0, le=200)
    radius: list[float] = spec([0.1, 0.2], gt=0.0, le=2.0, length=2, doc="trunk radius, m")
    height: list[float] = spec([2.0, 4.0], gt=0.0, le=30.0, length=2, doc="m")

    def validate(self) -> None:
        _check_ranges(self, "radius", "height")


@dataclass
class ObstacleConfig:
    x_range: list[float] = spec([2.0, 13.5], **_XY, doc="placement area, m")
    y_range: list[float] = spec([-3.5, 3.5], **_XY, doc="placement area, m")
    path_clearance: float = spec(0.6, ge=0.0, le=10.0, doc="min gap footprint-path, m")
    near_path_distance: float = spec(2.0, ge=0.0, le=20.0, doc="'near' means gap below this, m")
    near_path_fraction: float = spec(0.5, ge=0.0, le=1.0, doc="share of obstacles placed near")
    min_gap: float = spec(0.3, ge=0.0, le=10.0, doc="min gap between footprints, m")
    rocks: RockConfig = field(default_factory=RockConfig)
    trees: TreeConfig = field(default_factory=TreeConfig)

    def validate(self) -> None:
        _check_ranges(self, "x_range", "y_range")
        if self.near_path_distance < self.path_clearance:
            raise ValueError("near_path_distance: must be >= path_clearance")


@dataclass
class StoneConfig:
    count: int = spec(0, ge=0, le=500)
    x_range: list[float] = spec([2.0, 13.5], **_XY, doc="placement area, m")
    y_range: list[float] = spec([-3.5, 3.5], **_XY, doc="placement area, m")
    mass: list[float] = spec([0.2, 2.0], gt=0.0, le=50.0, length=2, doc="kg")
    density: float = spec(2600.0, ge=100.0, le=20000.0, doc="kg/m^3 (sets the size)")
    flatness: list[float] = spec([0.5, 0.8], gt=0.0, le=1.0, length=2, doc="height/width ratio")
    ellipsoid_fraction: float = spec(0.5, ge=0.0, le=1.0, doc="share of ellipsoids (rest boxes)")
    friction: float = spec(0.8, ge=0.0, le=5.0)
    damping: float = spec(0.01, ge=0.0, le=10.0, doc="free-joint damping (stops rocking), SI")
    min_gap: float = spec(0.1, ge=0.0, le=10.0, doc="min gap to other stones/obstacles, m")
    sleep: bool = spec(True, doc="stones start asleep (MuJoCo sleeping) until something touches them")
    sleep_tolerance: float = spec(0.01, gt=0.0, le=1.0, doc="MuJoCo sleep velocity tolerance")

    def validate(self) -> None:
        _check_ranges(self, "x_range", "y_range", "mass", "flatness")


@dataclass
class IceConfig:
    count: int = spec(0, ge=0, le=50)
    half_size: list[float] = spec([0.3, 0.6], gt=0.0, le=10.0, length=2, doc="half side, m")
    lateral_offset: float = spec(0.3, ge=0.0, le=10.0, doc="max centre offset from the path, m")
    friction: float = spec(0.1, ge=0.0, le=5.0)
    thickness: float = spec(0.01, gt=0.0, le=0.2, doc="m")
    blend: float = spec(0.3, ge=0.0, le=5.0, doc="levelled ring around a patch, m")

    def validate(self) -> None:
        _check_ranges(self, "half_size")


@dataclass
class PushConfig:
    time_s: float = spec(ge=0.0, le=36000.0, doc="start, sim time, s")
    force_n: list[float] = spec(ge=-5000.0, le=5000.0, length=3, doc="world frame, on the base, N")
    duration_s: float = spec(gt=0.0, le=60.0, doc="s")


@dataclass
class WorldConfig:
    """A world's recipe; :func:`generate_world` turns it and a seed into a model."""

    waypoints: list[list[float]] = spec(ge=-100.0, le=100.0, doc="[[x, y], ...], world, m")
    name: str = "world"
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    start: StartConfig = field(default_factory=StartConfig)
    obstacles: ObstacleConfig = field(default_factory=ObstacleConfig)
    stones: StoneConfig = field(default_factory=StoneConfig)
    icy_patches: IceConfig = field(default_factory=IceConfig)
    pushes: list[PushConfig] = field(default_factory=list)

    def validate(self) -> None:
        if not self.waypoints:
            raise ValueError("waypoints: must hold at least one [x, y]")
        for i, wp in enumerate(self.waypoints):
            if len(wp) != 2:
                raise ValueError(f"waypoints[{i}]: must be [x, y] (got {len(wp)} items)")


def load_world_config(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> WorldConfig:
    """Load ``'wild'``/``'flat'`` (from the package's ``config/worlds``) or a YAML path."""
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml") and not path.exists():
        path = WORLDS_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in WORLDS_DIR.glob("*.yaml")))
            raise ConfigError(str(name_or_path), "<world>", f"no world of that name (known: {known}; or a YAML path)")
    return load_yaml(WorldConfig, path, overrides)


# ----------------------------------------------------------------------------- world data
@dataclass(frozen=True)
class Obstacle:
    """A rock, tree or stone. ``pos``: centre (world, m); ``size``: MuJoCo geom size (m)."""

    name: str
    kind: str            # 'rock' | 'tree' | 'stone'
    shape: str           # MuJoCo geom type: 'ellipsoid' | 'box' | 'cylinder'
    pos: tuple[float, float, float]
    size: tuple[float, ...]
    yaw: float           # rad about world z
    static: bool
    footprint_radius: float  # horizontal bounding radius, m
    mass: float | None = None  # kg (movable only)


@dataclass(frozen=True)
class IcyPatch:
    """Axis-aligned low-friction rectangle; ``z_top`` is the ice surface (world, m)."""

    name: str
    center: tuple[float, float]
    half_size: tuple[float, float]
    z_top: float
    friction: float

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return (np.abs(x - self.center[0]) <= self.half_size[0]) & (np.abs(y - self.center[1]) <= self.half_size[1])


@dataclass(frozen=True, eq=False)
class HField:
    """The terrain grid. ``elevation[i, j]`` (read-only) is the world z (m) at
    ``x = origin[0] + j * resolution``, ``y = origin[1] + i * resolution`` (row 0 = lowest y).
    MuJoCo triangulates each cell; :meth:`height` interpolates bilinearly (same at vertices).

    ``size`` is MuJoCo's hfield size (rx, ry, z range, base thickness) and ``geom_pos`` the
    terrain geom's position (grid centre, z = elevation minimum).
    """

    origin: tuple[float, float]
    resolution: float
    elevation: np.ndarray
    size: tuple[float, float, float, float]
    geom_pos: tuple[float, float, float]

    @property
    def shape(self) -> tuple[int, int]:
        """(nrow along y, ncol along x)."""
        return self.elevation.shape  # type: ignore[return-value]

    def height(self, x: Any, y: Any) -> np.ndarray:
        """Bilinear height (m) at world (x, y); 0 outside the grid."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        ny, nx = self.elevation.shape
        u = (x - self.origin[0]) / self.resolution
        v = (y - self.origin[1]) / self.resolution
        inside = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
        j = np.clip(np.floor(u).astype(int), 0, nx - 2)
        i = np.clip(np.floor(v).astype(int), 0, ny - 2)
        fu, fv = np.clip(u - j, 0, 1), np.clip(v - i, 0, 1)
        e = self.elevation
        h = ((1 - fu) * (1 - fv) * e[i, j] + fu * (1 - fv) * e[i, j + 1]
             + (1 - fu) * fv * e[i + 1, j] + fu * fv * e[i + 1, j + 1])
        return np.where(inside, h, 0.0)

    def max_height(self, x: float, y: float, r: float) -> float:
        """Highest grid vertex (m) of the cells touched by the disc of radius r (m) at (x, y)."""
        res, (ox, oy) = self.resolution, self.origin
        j0, j1 = math.floor((x - r - ox) / res), math.ceil((x + r - ox) / res) + 1
        i0, i1 = math.floor((y - r - oy) / res), math.ceil((y + r - oy) / res) + 1
        window = self.elevation[max(i0, 0):max(i1, 0), max(j0, 0):max(j1, 0)]
        return float(window.max()) if window.size else 0.0


@dataclass
class World:
    """A generated world: ``mjcf`` is a complete model (robot included)."""

    name: str
    seed: int
    mjcf: str
    waypoints: list[tuple[float, float]]
    obstacles: list[Obstacle]
    icy_patches: list[IcyPatch]
    pushes: list[PushConfig]
    hfield: HField | None
    start_pose: tuple[float, float, float, float]  # x, y, z (base, m), yaw (rad)
    start_qpos: np.ndarray                        # full model qpos at the start (= keyframe 'start')
    config: WorldConfig

    def ground_height(self, x: Any, y: Any) -> np.ndarray | float:
        """Ground z (m) at world (x, y): height field (bilinear, 0 outside), ice tops on ice."""
        h = _ground(self.hfield, self.icy_patches, x, y)
        return float(h) if np.ndim(h) == 0 else h

    @property
    def path(self) -> np.ndarray:
        """Course polyline (N+1, 2): origin then the waypoints, m."""
        return course_polyline(self.waypoints)

    @property
    def static_obstacles(self) -> list[Obstacle]:
        return [o for o in self.obstacles if o.static]


def course_polyline(waypoints: Any) -> np.ndarray:
    """Origin followed by the waypoints, (N+1, 2), m."""
    return np.vstack([[0.0, 0.0], np.asarray(waypoints, dtype=float).reshape(-1, 2)])


def distance_to_path(path: np.ndarray, x: Any, y: Any) -> np.ndarray:
    """Horizontal distance (m) from points to the polyline ``path`` (N, 2)."""
    p = np.stack(np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float)), axis=-1)[..., None, :]
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1).min(-1)


# ----------------------------------------------------------------------------- terrain
def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _value_noise(rng: np.random.Generator, xs: np.ndarray, ys: np.ndarray, wavelength: float) -> np.ndarray:
    """Smooth noise in [-1, 1] on the grid (len(ys), len(xs)): random lattice, smoothstep blend."""
    u = (xs - xs[0]) / wavelength
    v = (ys - ys[0]) / wavelength
    lattice = rng.uniform(-1.0, 1.0, size=(int(v[-1]) + 2, int(u[-1]) + 2))
    j, i = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = _smoothstep(u - j)[None, :], _smoothstep(v - i)[:, None]
    a, b = lattice[np.ix_(i, j)], lattice[np.ix_(i, j + 1)]
    c, d = lattice[np.ix_(i + 1, j)], lattice[np.ix_(i + 1, j + 1)]
    return (a * (1 - fu) + b * fu) * (1 - fv) + (c * (1 - fu) + d * fu) * fv


def _rough(rng: np.random.Generator, cfg: RoughConfig, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    noise = np.zeros((len(ys), len(xs)))
    for k in range(cfg.octaves):
        noise += cfg.persistence ** k * _value_noise(rng, xs, ys, cfg.wavelength / 2 ** k)
    peak = np.abs(noise).max()
    return noise * (cfg.amplitude / peak) if peak > 0 else noise


def _cobbles(rng: np.random.Generator, cfg: CobbleConfig, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Rounded bumps (cos^2 profile) on a jittered grid; overlapping bumps take the max."""
    out = np.zeros((len(ys), len(xs)))
    if not cfg.enabled:
        return out
    cx = np.arange(cfg.x_range[0] + cfg.spacing / 2, cfg.x_range[1], cfg.spacing)
    cy = np.arange(cfg.y_range[0] + cfg.spacing / 2, cfg.y_range[1], cfg.spacing)
    res = xs[1] - xs[0]
    for y0 in cy:
        for x0 in cx:
            x, y = x0 + rng.uniform(-cfg.jitter, cfg.jitter), y0 + rng.uniform(-cfg.jitter, cfg.jitter)
            r, h = rng.uniform(*cfg.radius), rng.uniform(*cfg.height)
            j0, j1 = np.searchsorted(xs, [x - r - res, x + r + res])
            i0, i1 = np.searchsorted(ys, [y - r - res, y + r + res])
            d = np.hypot(xs[None, j0:j1] - x, ys[i0:i1, None] - y)
            bump = np.where(d < r, h * np.cos(0.5 * np.pi * d / r) ** 2, 0.0)
            out[i0:i1, j0:j1] = np.maximum(out[i0:i1, j0:j1], bump)
    return out


def _flat_mask(cfg: WorldConfig, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """0 where the ground must be flat (start), 1 where fully rough, smooth in between."""
    t = cfg.terrain
    along = _smoothstep((xs[None, :] - t.flat_x) / t.ramp) if t.ramp > 0 else (xs[None, :] >= t.flat_x) * 1.0
    r = np.hypot(xs[None, :], ys[:, None])
    radial = _smoothstep((r - cfg.start.flat_radius) / max(t.ramp, 1e-9))
    return along * radial


def _snap(v: float, origin: float, res: float) -> float:
    """Nearest grid line to v (rounded to 1 nm so the numbers print cleanly)."""
    return round(origin + round((v - origin) / res) * res, 9)


def _place_icy_patches(rng: np.random.Generator, cfg: WorldConfig, path: np.ndarray,
                       elev: np.ndarray | None, xs: np.ndarray | None, ys: np.ndarray | None) -> list[IcyPatch]:
    """Rectangles centred near the path; levels (and recesses) ``elev`` in place when given."""
    ice, patches = cfg.icy_patches, []
    seg = np.diff(path, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    for k in range(ice.count):
        for _ in range(_MAX_TRIES):
            s = rng.choice(len(seg), p=lengths / lengths.sum())
            t = rng.uniform(0.0, 1.0)
            normal = np.array([-seg[s, 1], seg[s, 0]]) / lengths[s]
            c = path[s] + t * seg[s] + normal * rng.uniform(-ice.lateral_offset, ice.lateral_offset)
            hx, hy = rng.uniform(*ice.half_size), rng.uniform(*ice.half_size)
            if xs is not None:  # snap the rectangle's edges to grid lines
                res = xs[1] - xs[0]
                x0, x1 = _snap(c[0] - hx, xs[0], res), _snap(c[0] + hx, xs[0], res)
                y0, y1 = _snap(c[1] - hy, ys[0], res), _snap(c[1] + hy, ys[0], res)
                if x1 - x0 < 2 * res or y1 - y0 < 2 * res or x0 <= xs[0] or x1 >= xs[-1] \
                        or y0 <= ys[0] or y1 >= ys[-1]:
                    continue
                c, hx, hy = np.array([(x0 + x1) / 2, (y0 + y1) / 2]), (x1 - x0) / 2, (y1 - y0) / 2
            # keep the levelled ring off the flat start area and off other patches
            margin = ice.blend + (xs[1] - xs[0] if xs is not None else 0.0)
            if c[0] - hx - margin < cfg.terrain.flat_x or \
                    math.hypot(max(abs(c[0]) - hx, 0.0), max(abs(c[1]) - hy, 0.0)) < cfg.start.flat_radius + margin:
                continue
            if any(abs(c[0] - p.center[0]) < hx + p.half_size[0] + 2 * margin and
                   abs(c[1] - p.center[1]) < hy + p.half_size[1] + 2 * margin for p in patches):
                continue
            break
        else:
            raise RuntimeError(f"icy_patches: could not place patch {k}; lower count or half_size")
        z_top = 0.0
        if elev is not None:
            gx, gy = np.abs(xs[None, :] - c[0]), np.abs(ys[:, None] - c[1])
            inside = (gx <= hx + 1e-9) & (gy <= hy + 1e-9)
            z_top = round(float(elev[inside].mean()), _ELEVATION_DECIMALS)
            # level within one cell of the rectangle, then blend back over `blend`
            gap = np.hypot(np.maximum(gx - hx, 0.0), np.maximum(gy - hy, 0.0)) - (xs[1] - xs[0]) - 1e-9
            w = 1.0 - _smoothstep(gap / ice.blend) if ice.blend > 0 else (gap <= 0) * 1.0
            elev[:] = w * z_top + (1.0 - w) * elev
            strictly = (gx < hx - 1e-9) & (gy < hy - 1e-9)
            elev[strictly] = z_top - ice.thickness
        else:
            z_top = ice.thickness  # on the plane
        patches.append(IcyPatch(f"ice_{k:02d}", (float(c[0]), float(c[1])), (float(hx), float(hy)),
                                float(z_top), ice.friction))
    return patches


# ----------------------------------------------------------------------------- obstacles
def _rect_gap(patch: IcyPatch, x: float, y: float) -> float:
    """Horizontal distance from a point to a patch rectangle, m (0 inside)."""
    return math.hypot(max(abs(x - patch.center[0]) - patch.half_size[0], 0.0),
                      max(abs(y - patch.center[1]) - patch.half_size[1], 0.0))


def _place_static(rng: np.random.Generator, cfg: WorldConfig, path: np.ndarray, ground: Any,
                  patches: list[IcyPatch], placed: list[Obstacle]) -> list[Obstacle]:
    """Rocks then trees, off the path by the clearance, some near it."""
    oc = cfg.obstacles
    seg = np.diff(path, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    out: list[Obstacle] = []
    jobs = [("rock", k) for k in range(oc.rocks.count)] + [("tree", k) for k in range(oc.trees.count)]
    for kind, k in jobs:
        for _ in range(_MAX_TRIES):
            yaw = float(rng.uniform(-math.pi, math.pi))
            if kind == "rock":
                a, b = sorted(rng.uniform(*oc.rocks.radius, size=2), reverse=True)
                h = rng.uniform(*oc.rocks.height)
                shape = "box" if rng.random() < oc.rocks.box_fraction else "ellipsoid"
                r_fp = math.hypot(a, b) if shape == "box" else a
            else:
                a = rng.uniform(*oc.trees.radius)
                h = rng.uniform(*oc.trees.height)
                shape, r_fp = "cylinder", a
            if rng.random() < oc.near_path_fraction:
                s = rng.choice(len(seg), p=lengths / lengths.sum())
                normal = np.array([-seg[s, 1], seg[s, 0]]) / lengths[s]
                gap = rng.uniform(oc.path_clearance, oc.near_path_distance)
                xy = path[s] + rng.uniform() * seg[s] + rng.choice([-1.0, 1.0]) * normal * (gap + r_fp)
            else:
                xy = np.array([rng.uniform(*oc.x_range), rng.uniform(*oc.y_range)])
            x, y = float(xy[0]), float(xy[1])
            ok = (oc.x_range[0] <= x <= oc.x_range[1] and oc.y_range[0] <= y <= oc.y_range[1]
                  and distance_to_path(path, x, y) - r_fp >= oc.path_clearance
                  and math.hypot(x, y) - r_fp >= cfg.start.flat_radius
                  and all(_rect_gap(p, x, y) >= r_fp + oc.min_gap for p in patches)
                  and all(math.hypot(x - o.pos[0], y - o.pos[1]) >= r_fp + o.footprint_radius + oc.min_gap
                          for o in placed + out))
            if ok:
                break
        else:
            raise RuntimeError(f"obstacles: could not place {kind} {k}; lower the count or clearance")
        z0 = float(ground(x, y))
        if kind == "rock":
            c = h / 0.7  # vertical semi-axis (half height): 70 % of it shows above the ground
            size, z = (a, b, c), z0 + h - c
        else:
            size, z = (a, (h + 0.2) / 2), z0 + h / 2 - 0.1  # 0.2 m buried
            yaw = 0.0
        out.append(Obstacle(f"{kind}_{k:02d}", kind, shape, (x, y, z), tuple(float(v) for v in size), yaw,
                            True, float(r_fp)))
    return out


def _place_stones(rng: np.random.Generator, cfg: WorldConfig, highest_ground: Any, patches: list[IcyPatch],
                  placed: list[Obstacle]) -> list[Obstacle]:
    """Free stones just above the ground (``highest_ground(x, y, r)``: max z within r of (x, y)),
    away from obstacles, ice and the start area."""
    sc = cfg.stones
    out: list[Obstacle] = []
    for k in range(sc.count):
        for _ in range(_MAX_TRIES):
            mass = float(rng.uniform(*sc.mass))
            aspect = np.array([rng.uniform(0.8, 1.25), rng.uniform(0.8, 1.25), rng.uniform(*sc.flatness)])
            shape = "ellipsoid" if rng.random() < sc.ellipsoid_fraction else "box"
            unit_volume = (4.0 / 3.0 * math.pi if shape == "ellipsoid" else 8.0) * float(np.prod(aspect))
            size = aspect * (mass / sc.density / unit_volume) ** (1.0 / 3.0)  # semi-axes / half sizes, m
            r_fp = float(math.hypot(size[0], size[1]) if shape == "box" else size[:2].max())
            x, y = float(rng.uniform(*sc.x_range)), float(rng.uniform(*sc.y_range))
            yaw = float(rng.uniform(-math.pi, math.pi))
            ok = (math.hypot(x, y) - r_fp >= cfg.start.flat_radius
                  and all(_rect_gap(p, x, y) >= r_fp + sc.min_gap for p in patches)
                  and all(math.hypot(x - o.pos[0], y - o.pos[1]) >= r_fp + o.footprint_radius + sc.min_gap
                          for o in placed + out))
            if ok:
                break
        else:
            raise RuntimeError(f"stones: could not place stone {k}; lower the count")
        pos = (x, y, highest_ground(x, y, r_fp) + float(size[2]) + 0.002)
        out.append(Obstacle(f"stone_{k:02d}", "stone", shape, pos, tuple(float(v) for v in size), yaw,
                            False, r_fp, mass))
    return out


# ----------------------------------------------------------------------------- MJCF
def _yaw_quat(yaw: float) -> str:
    return fmt(math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))


def _obstacle_xml(o: Obstacle, stones: StoneConfig | None = None) -> str:
    rgba = {"rock": "0.45 0.42 0.4 1", "tree": "0.4 0.28 0.15 1", "stone": "0.55 0.5 0.45 1"}[o.kind]
    geom = (f'<geom name="{o.name}" type="{o.shape}" size="{fmt(*o.size)}" group="{WORLD_GEOM_GROUP}" '
            f'{_WORLD_BITS} rgba="{rgba}"')
    if o.static:
        return f'    {geom} pos="{fmt(*o.pos)}" quat="{_yaw_quat(o.yaw)}"/>'
    assert stones is not None
    sleep = ' sleep="init"' if stones.sleep else ""
    return (f'    <body name="{o.name}" pos="{fmt(*o.pos)}" quat="{_yaw_quat(o.yaw)}"{sleep}>\n'
            f'      <joint name="{o.name}_joint" type="free" damping="{fmt(stones.damping)}"/>\n'
            f'      {geom} mass="{fmt(o.mass)}" friction="{fmt(stones.friction)}"/>\n'
            f'    </body>')


def _hfield_xml(hf: HField, friction: float) -> tuple[str, str]:
    ny, nx = hf.shape
    rows = hf.elevation[::-1]  # MuJoCo's XML lists the highest-y row first
    data = " ".join(f"{v:.{_ELEVATION_DECIMALS}f}" for v in rows.ravel())
    asset = f'    <hfield name="terrain" nrow="{ny}" ncol="{nx}" size="{fmt(*hf.size)}" elevation="{data}"/>'
    geom = (f'    <geom name="terrain" type="hfield" hfield="terrain" pos="{fmt(*hf.geom_pos)}" '
            f'group="{TERRAIN_GEOM_GROUP}" {_WORLD_BITS} friction="{fmt(friction)}" rgba="0.45 0.55 0.4 1"/>')
    return asset, geom


def _ice_xml(p: IcyPatch, thickness: float) -> str:
    return (f'    <geom name="{p.name}" type="box" size="{fmt(*p.half_size, thickness / 2)}" '
            f'pos="{fmt(*p.center, p.z_top - thickness / 2)}" group="{WORLD_GEOM_GROUP}" {_WORLD_BITS} '
            f'priority="{ICE_PRIORITY}" condim="3" friction="{fmt(p.friction)} 0.005 0.0001" '
            f'solref="0.005 1" rgba="0.75 0.9 1 1"/>')


def _terrain(rng: np.random.Generator, cfg: WorldConfig, path: np.ndarray) -> tuple[HField | None, list[IcyPatch]]:
    """Height field (None when disabled) and the icy patches levelled into it."""
    if not cfg.terrain.enabled:
        return None, _place_icy_patches(rng, cfg, path, None, None, None)
    t = cfg.terrain
    nx = int(round((t.x_range[1] - t.x_range[0]) / t.resolution)) + 1
    ny = int(round((t.y_range[1] - t.y_range[0]) / t.resolution)) + 1
    xs = t.x_range[0] + t.resolution * np.arange(nx)
    ys = t.y_range[0] + t.resolution * np.arange(ny)
    elev = (_rough(rng, t.rough, xs, ys) + _cobbles(rng, t.cobblestones, xs, ys)) * _flat_mask(cfg, xs, ys)
    patches = _place_icy_patches(rng, cfg, path, elev, xs, ys)
    elev = np.round(elev, _ELEVATION_DECIMALS) + 0.0  # exactly what the MJCF holds; no -0.0
    elev.setflags(write=False)
    lo, hi = float(elev.min()), float(elev.max())
    rx, ry = (nx - 1) * t.resolution / 2, (ny - 1) * t.resolution / 2
    hfield = HField((float(xs[0]), float(ys[0])), t.resolution, elev,
                    (rx, ry, max(hi - lo, 1e-6), t.base_thickness), (float(xs[0] + rx), float(ys[0] + ry), lo))
    return hfield, patches


def _ground(hfield: HField | None, patches: list[IcyPatch], x: Any, y: Any) -> np.ndarray:
    """Ground z (m): height field (bilinear, 0 outside; 0 everywhere without one), ice tops on ice."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    h = hfield.height(x, y) if hfield is not None else np.zeros(np.broadcast(x, y).shape)
    for p in patches:
        h = np.where(p.contains(x, y), p.z_top, h)
    return h


def _world_mjcf(cfg: WorldConfig, seed: int, robot: Go2Config, hfield: HField | None, statics: list[Obstacle],
                patches: list[IcyPatch], stones: list[Obstacle], start_pose: tuple[float, ...],
                start_qpos: np.ndarray) -> str:
    sleep_tol = cfg.stones.sleep_tolerance if stones and cfg.stones.sleep else None
    lines = [f'<mujoco model="{cfg.name}_seed{seed}">', go2_model.option_xml(robot, sleep_tol)]
    if hfield is not None:
        asset, terrain_geom = _hfield_xml(hfield, cfg.terrain.friction)
        lines += ["  <asset>", asset, "  </asset>"]
    else:
        terrain_geom = (f'    <geom name="floor" type="plane" size="0 0 0.05" group="{WORLD_GEOM_GROUP}" '
                        f'{_WORLD_BITS} rgba="0.5 0.6 0.5 1"/>')
    lines += ["  <worldbody>",
              '    <light name="sun" pos="0 0 6" dir="0.3 0.2 -1" directional="true"/>',
              go2_model.robot_body_xml(robot, start_pose[:3], start_pose[3]),  # first body: qpos[0:19]
              terrain_geom]
    lines += [_obstacle_xml(o) for o in statics]
    lines += [_ice_xml(p, cfg.icy_patches.thickness) for p in patches]
    lines += [_obstacle_xml(s, cfg.stones) for s in stones]
    lines += ["  </worldbody>",
              "  <actuator>", go2_model.robot_actuator_xml(robot), "  </actuator>",
              "  <sensor>", go2_model.robot_sensor_xml(robot), "  </sensor>",
              "  <keyframe>", go2_model.key_xml("start", start_qpos), "  </keyframe>",
              "</mujoco>", ""]
    return "\n".join(lines)


def generate_world(cfg: WorldConfig, seed: int, robot: Go2Config | None = None) -> World:
    """Build the world for ``seed`` with ``numpy.random.default_rng(seed)``.

    Same config and seed -> byte-identical ``mjcf`` and identical arrays. ``robot`` defaults to
    the package's ``go2.yaml``.
    """
    robot = robot if robot is not None else go2_model.load_robot_config()
    rng = np.random.default_rng(seed)
    path = course_polyline(cfg.waypoints)
    hfield, patches = _terrain(rng, cfg, path)

    def ground(x: Any, y: Any) -> np.ndarray:
        return _ground(hfield, patches, x, y)

    def highest(x: float, y: float, r: float) -> float:
        return hfield.max_height(x, y, r) if hfield is not None else 0.0

    statics = _place_static(rng, cfg, path, ground, patches, [])
    stones = _place_stones(rng, cfg, highest, patches, statics)

    z = float(ground(0.0, 0.0)) + go2_model.standing_height(robot, robot.poses.stand) + cfg.start.drop
    start_pose = (0.0, 0.0, round(z, 9), 0.0)
    start_qpos = np.concatenate([go2_model.stand_qpos(robot, *start_pose)]
                                + [np.array([*s.pos, math.cos(s.yaw / 2), 0.0, 0.0, math.sin(s.yaw / 2)])
                                   for s in stones])
    mjcf = _world_mjcf(cfg, seed, robot, hfield, statics, patches, stones, start_pose, start_qpos)
    return World(cfg.name, seed, mjcf, [(float(x), float(y)) for x, y in cfg.waypoints],
                 statics + stones, patches, list(cfg.pushes), hfield, start_pose, start_qpos, cfg)
