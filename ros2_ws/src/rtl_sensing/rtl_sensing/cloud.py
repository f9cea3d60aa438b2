"""Depth points to the world (``odom``) frame: transform, region of interest, voxel grid (ROS-free).

Input: ``(N, 3)`` points in the camera's REP-103 optical frame (x right, y down, z forward), as
``Simulator.camera_points()`` and ``/camera/points`` give them, plus the estimated base pose in
``odom`` at the cloud's stamp. The camera mounting (``base_link`` -> optical frame) comes from the
robot description (:func:`camera_mount`): site ``depth_camera`` at ``depth_camera.pos`` in the
trunk, looking along trunk +x pitched down by ``depth_camera.pitch_down``; MuJoCo camera axes
(x right, y up, looking along -z), and the optical frame is that frame turned 180 deg about x.

Pipeline (:meth:`CloudProcessor.process`):

1. stamp check against ``now``: older than ``max_age_s`` -> ``stale``; newer than
   ``now + future_tolerance_s`` -> ``future`` (both rejected, nothing returned);
2. the base tilted by more than ``max_tilt`` (the angle between its z axis and the vertical, from the
   estimated attitude) -> ``tilted``: at such attitudes (a push, a near fall) a small attitude error
   puts far ground points above the obstacle clearance, and the map keeps a cell's highest point, so
   one such cloud once walled in a waypoint for 50 s (``docs/safety.md``, "The map after a near fall");
3. drop non-finite points (counted); nothing left -> ``empty`` (or ``all_nan``);
4. ``p_world = R_wb (R_bc p + t_bc) + p_wb``;
5. region of interest, relative to the base position with world-aligned axes: horizontal range
   in [``range_min``, ``range_max``], height ``z - z_base`` in [``z_min``, ``z_max``];
   nothing left -> ``empty_roi``;
6. voxel grid of side ``voxel_size``: one point per occupied voxel, the mean of its points
   (``voxel_size`` 0 disables it).

A rejected cloud returns ``ok = False`` with a ``status`` key and a one-line ``reason``; the map
is expected to keep its last state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from rtl_common.config import load_yaml, spec
from rtl_common.geometry import quat_to_matrix

CONFIG = Path(__file__).with_name("config") / "cloud.yaml"

# Optical frame -> MuJoCo camera frame (and back): 180 deg about x.
OPTICAL_TO_CAMERA = np.diag([1.0, -1.0, -1.0])


@dataclass
class CloudConfig:
    """Point-cloud processing parameters (``config/cloud.yaml``). Units: m, s."""

    max_age_s: float = spec(0.5, gt=0.0, le=10.0, doc="reject clouds older than this (now - stamp), s")
    future_tolerance_s: float = spec(0.1, ge=0.0, le=1.0, doc="reject clouds stamped later than now + this, s")
    range_min: float = spec(0.2, ge=0.0, le=10.0, doc="ROI: min horizontal distance from the base, m")
    range_max: float = spec(6.0, gt=0.0, le=50.0, doc="ROI: max horizontal distance from the base, m")
    z_min: float = spec(-0.8, ge=-10.0, le=10.0, doc="ROI: min height relative to the base, m")
    z_max: float = spec(0.8, ge=-10.0, le=10.0, doc="ROI: max height relative to the base, m")
    voxel_size: float = spec(0.03, ge=0.0, le=1.0, doc="voxel side, m (0: no downsampling)")
    min_points: int = spec(1, ge=1, le=100000, doc="fewer valid points than this = empty cloud")
    max_tilt: float = spec(0.35, ge=0.0, le=3.15,
                           doc="reject clouds while the base is tilted more than this from the vertical, rad (0: no limit)")

    def validate(self) -> None:
        if self.range_min >= self.range_max:
            raise ValueError(f"range_min ({self.range_min}) must be < range_max ({self.range_max})")
        if self.z_min >= self.z_max:
            raise ValueError(f"z_min ({self.z_min}) must be < z_max ({self.z_max})")


def load_cloud_config(path: str | Path | None = None, overrides: dict | None = None) -> CloudConfig:
    return load_yaml(CloudConfig, path or CONFIG, overrides)


def camera_mount(robot: Any) -> tuple[np.ndarray, np.ndarray]:
    """(R_bc, t_bc): optical frame of the depth camera in ``base_link`` (rotation, position m),
    from a ``Go2Config`` (duck-typed: ``robot.depth_camera.pos``, ``.pitch_down``)."""
    p = float(robot.depth_camera.pitch_down)
    x_cam = np.array([0.0, -1.0, 0.0])                     # image right = trunk -y
    y_cam = np.array([math.sin(p), 0.0, math.cos(p)])      # image up
    r_b_cam = np.stack([x_cam, y_cam, np.cross(x_cam, y_cam)], axis=1)   # MuJoCo camera axes in base
    return r_b_cam @ OPTICAL_TO_CAMERA, np.asarray(robot.depth_camera.pos, dtype=float).copy()


@dataclass
class CloudResult:
    """Outcome of one cloud. ``points``: (M, 3) float32, world frame, m."""

    ok: bool
    status: str          # ok | stale | future | empty | all_nan | empty_roi | bad_shape | bad_pose | tilted
    reason: str
    stamp: float
    points: np.ndarray
    n_in: int = 0
    n_finite: int = 0
    n_roi: int = 0


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """Mean of the points in each occupied voxel of side ``voxel`` (m); order by voxel key."""
    if voxel <= 0.0 or len(points) == 0:
        return points
    keys = np.floor(points / voxel).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    out = np.empty((len(counts), 3), dtype=np.float64)
    for d in range(3):
        out[:, d] = np.bincount(inverse, weights=points[:, d], minlength=len(counts)) / counts
    return out


class CloudProcessor:
    """Camera points -> world points. ``mount``: (R_bc, t_bc) from :func:`camera_mount`."""

    def __init__(self, cfg: CloudConfig | None = None, mount: tuple[np.ndarray, np.ndarray] | None = None,
                 robot: Any = None) -> None:
        self.cfg = cfg if cfg is not None else load_cloud_config()
        if mount is None:
            if robot is None:
                from rtl_sim_bridge.go2_model import load_robot_config  # the robot description
                robot = load_robot_config()
            mount = camera_mount(robot)
        self.r_bc = np.asarray(mount[0], dtype=float)
        self.t_bc = np.asarray(mount[1], dtype=float)
        self.counts: dict[str, int] = {}

    def _result(self, status: str, reason: str, stamp: float, **kw: Any) -> CloudResult:
        self.counts[status] = self.counts.get(status, 0) + 1
        return CloudResult(status == "ok", status, reason, stamp, kw.pop("points", np.zeros((0, 3), np.float32)), **kw)

    def process(self, points: np.ndarray, stamp: float, now: float, base_position: Sequence[float],
                base_quat_wxyz: Sequence[float]) -> CloudResult:
        """Transform one cloud (stamp and now in s, same clock) with the base pose at ``stamp``."""
        c = self.cfg
        pts = np.asarray(points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            return self._result("bad_shape", f"cloud rejected: shape {pts.shape}, expected (N, 3)", stamp)
        n_in = len(pts)
        age = now - stamp
        if not (math.isfinite(stamp) and math.isfinite(now)):
            return self._result("stale", "cloud rejected: non-finite stamp", stamp, n_in=n_in)
        if age > c.max_age_s:
            return self._result("stale", f"cloud rejected: {age:.3f} s old > max_age_s {c.max_age_s}", stamp, n_in=n_in)
        if age < -c.future_tolerance_s:
            return self._result("future", f"cloud rejected: stamped {-age:.3f} s in the future", stamp, n_in=n_in)
        pos = np.asarray(base_position, dtype=float)
        quat = np.asarray(base_quat_wxyz, dtype=float)
        if not (np.isfinite(pos).all() and np.isfinite(quat).all() and np.linalg.norm(quat) > 1e-6):
            return self._result("bad_pose", "cloud rejected: non-finite base pose", stamp, n_in=n_in)
        r_wb = quat_to_matrix(quat)
        tilt = math.acos(min(1.0, max(-1.0, float(r_wb[2, 2]))))
        if c.max_tilt > 0.0 and tilt > c.max_tilt:
            return self._result("tilted", f"cloud rejected: base tilted {tilt:.2f} rad > max_tilt {c.max_tilt}",
                                stamp, n_in=n_in)
        finite = np.isfinite(pts).all(axis=1)
        n_finite = int(finite.sum())
        if n_finite < c.min_points:
            status = "all_nan" if n_in > 0 else "empty"
            what = f"all {n_in} points non-finite" if n_in > 0 else "no points"
            return self._result(status, f"cloud rejected: {what}", stamp, n_in=n_in, n_finite=n_finite)
        p = pts[finite].astype(np.float64)
        r_wc = r_wb @ self.r_bc
        t_wc = r_wb @ self.t_bc + pos
        pw = p @ r_wc.T + t_wc
        d = pw - pos
        rng2 = d[:, 0] ** 2 + d[:, 1] ** 2
        keep = ((rng2 >= c.range_min ** 2) & (rng2 <= c.range_max ** 2) & (d[:, 2] >= c.z_min) & (d[:, 2] <= c.z_max))
        n_roi = int(keep.sum())
        if n_roi < c.min_points:
            return self._result("empty_roi", f"cloud rejected: none of {n_finite} points in the region of interest",
                                stamp, n_in=n_in, n_finite=n_finite)
        out = voxel_downsample(pw[keep], c.voxel_size).astype(np.float32)
        dropped = n_in - n_finite
        reason = f"{len(out)} points from {n_in}" + (f" ({dropped} non-finite dropped)" if dropped else "")
        return self._result("ok", reason, stamp, points=out, n_in=n_in, n_finite=n_finite, n_roi=n_roi)
