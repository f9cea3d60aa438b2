"""Synthetic maps from a world's own geometry (tests and benchmarks only; never the control path).

Obstacles are duck-typed like ``rtl_sim_bridge.world.Obstacle``: ``shape`` ('ellipsoid' | 'box'
| 'cylinder'), ``pos`` (x, y, z) m, ``size`` (MuJoCo geom size) m, ``yaw`` rad.
"""
from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np


def footprint_mask(obstacle: Any, xs: np.ndarray, ys: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Bool (len(ys), len(xs)): cell centres inside the obstacle's horizontal footprint grown by
    ``margin`` (m). Ellipsoid: the ellipse of its horizontal semi-axes; box: its rectangle;
    cylinder: its circle."""
    x0, y0 = obstacle.pos[0], obstacle.pos[1]
    c, s = math.cos(obstacle.yaw), math.sin(obstacle.yaw)
    dx, dy = xs[None, :] - x0, ys[:, None] - y0
    u, v = c * dx + s * dy, -s * dx + c * dy          # obstacle frame
    if obstacle.shape == "cylinder":
        return np.hypot(u, v) <= obstacle.size[0] + margin
    a, b = obstacle.size[0] + margin, obstacle.size[1] + margin
    if obstacle.shape == "box":
        return (np.abs(u) <= a) & (np.abs(v) <= b)
    return (u / a) ** 2 + (v / b) ** 2 <= 1.0


def rasterise(obstacles: Iterable[Any], resolution: float, x_range: tuple[float, float],
              y_range: tuple[float, float], margin: float = 0.0) -> tuple[np.ndarray, tuple[float, float]]:
    """(mask (ny, nx) bool, origin) of the obstacles' footprints on a grid laid out like
    :class:`rtl_navigation.bev_map.BevMap` (cell (0, 0) corner at (x_range[0], y_range[0]))."""
    nx = int(round((x_range[1] - x_range[0]) / resolution))
    ny = int(round((y_range[1] - y_range[0]) / resolution))
    xs = x_range[0] + (np.arange(nx) + 0.5) * resolution
    ys = y_range[0] + (np.arange(ny) + 0.5) * resolution
    mask = np.zeros((ny, nx), dtype=bool)
    for o in obstacles:
        mask |= footprint_mask(o, xs, ys, margin)
    return mask, (float(x_range[0]), float(y_range[0]))
