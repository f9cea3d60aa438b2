"""Test helper: a route through a generated world that keeps clear of static obstacles and ice.

Dijkstra on a coarse grid (8-connected) from the start through the course waypoints; cells
closer than ``clearance`` to a static obstacle's footprint or to an icy patch are blocked.
Only for in-process walking tests (the system proper plans from its own map).
"""
from __future__ import annotations

import heapq
import math

import numpy as np


def blocked_grid(world, x_range, y_range, res: float, clearance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xs = np.arange(x_range[0], x_range[1] + 1e-9, res)
    ys = np.arange(y_range[0], y_range[1] + 1e-9, res)
    gx, gy = np.meshgrid(xs, ys)
    blocked = np.zeros(gx.shape, dtype=bool)
    for o in world.static_obstacles:
        blocked |= np.hypot(gx - o.pos[0], gy - o.pos[1]) < o.footprint_radius + clearance
    for p in world.icy_patches:
        dx = np.maximum(np.abs(gx - p.center[0]) - p.half_size[0], 0.0)
        dy = np.maximum(np.abs(gy - p.center[1]) - p.half_size[1], 0.0)
        blocked |= np.hypot(dx, dy) < clearance
    return xs, ys, blocked


def _dijkstra(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
    ny, nx = blocked.shape
    dist = {start: 0.0}
    prev: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(0.0, start)]
    steps = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    while heap:
        d, node = heapq.heappop(heap)
        if node == goal:
            break
        if d > dist.get(node, math.inf):
            continue
        i, j = node
        for di, dj, c in steps:
            n = (i + di, j + dj)
            if 0 <= n[0] < ny and 0 <= n[1] < nx and not blocked[n]:
                nd = d + c
                if nd < dist.get(n, math.inf):
                    dist[n] = nd
                    prev[n] = node
                    heapq.heappush(heap, (nd, n))
    if goal not in dist:
        raise ValueError("no route")
    path = [goal]
    while path[-1] != start:
        path.append(prev[path[-1]])
    return path[::-1]


def clear_route(world, clearance: float = 0.45, res: float = 0.1) -> np.ndarray:
    """Polyline (N, 2) from the origin past every waypoint, clear of statics and ice.

    A waypoint inside a blocked cell is replaced by the nearest free cell.
    """
    xs, ys, blocked = blocked_grid(world, (-1.0, 14.5), (-3.5, 3.5), res, clearance)

    def cell(p) -> tuple[int, int]:
        return int(round((p[1] - ys[0]) / res)), int(round((p[0] - xs[0]) / res))

    def nearest_free(c: tuple[int, int]) -> tuple[int, int]:
        if not blocked[c]:
            return c
        free = np.argwhere(~blocked)
        k = int(np.argmin(np.hypot(free[:, 0] - c[0], free[:, 1] - c[1])))
        return int(free[k, 0]), int(free[k, 1])

    pts = [(0.0, 0.0)] + [tuple(w) for w in world.waypoints]
    route: list[tuple[int, int]] = []
    for a, b in zip(pts[:-1], pts[1:]):
        ca, cb = nearest_free(cell(a)), nearest_free(cell(b))
        seg = _dijkstra(blocked, ca, cb)
        route += seg if not route else seg[1:]
    return np.array([(xs[j], ys[i]) for i, j in route])
