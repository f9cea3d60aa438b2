"""Candidate-spline local planner (REFERENCE §6; ROS-free, numpy-vectorised).

Candidates, in the robot frame (x forward, y left), built once: for each step size ``L`` (m),
end bearing ``b`` in ``[-heading_span, heading_span]`` and end direction ``e`` in
``[-end_direction_span, end_direction_span]`` (5 x 5 x 10 = 250 by default) a cubic Hermite
spline from ``p0 = 0`` with tangent ``m0 = L (1, 0)`` (the robot's heading) to
``p1 = L (cos b, sin b)`` with tangent ``m1 = L (cos(b + e), sin(b + e))``.

Each candidate is resampled every ``sample_spacing`` metres of arc length up to the horizon
``vx * horizon_s`` (0.6 m by default); a spline shorter than the horizon is continued straight
along its end tangent, so every candidate is scored over the same distance. Score:
``sum_k cost(p_k) * ds + terminal_weight * cost(p_K)`` on the cost map (nearest cell). A
candidate touching a blocked cell is discarded (when the robot itself stands in a blocked cell,
e.g. inside the inflation of an obstacle, only candidates that end blocked are discarded, so it
can get out).

Output: ``vx`` (m/s, the configured speed reached at ``vx_rate_limit`` m/s^2 from standstill:
a step of 0.4 m/s is the edge of the teacher's safety set) and ``wz = vx * dtheta / s1`` from the
best candidate's first segment (its heading change over the first ``wz_lookahead`` metres),
clipped to ``+-wz_max`` and rate-limited to ``wz_rate_limit`` rad/s^2 (turning steps make the
walking robot fall), plus the chosen spline as poses ``(x, y, yaw)`` for ``nav_msgs/Path``.

Stop (vx = 0 at once, or braking at ``vx_rate_limit`` for ``done``; wz ramped to 0 by the rate
limit) with a status the node logs: ``blocked`` (every candidate hits an obstacle), and, via
:meth:`SplinePlanner.stop`, whatever the caller decides (``done``, ``unreachable`` ...).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rtl_common.tracking import RateLimiter
from rtl_navigation.costmap import CostMapResult
from rtl_navigation.nav_config import PlannerConfig


BRAKING_STOPS = ("done", "blind")   # planned stops: vx brakes at vx_rate_limit (others stop at once)


@dataclass
class PlanResult:
    """One planning cycle's reference. ``path``: (P, 3) poses (x m, y m, yaw rad) in ``odom``."""

    stamp: float
    vx: float                  # m/s
    wz: float                  # rad/s, clipped and rate-limited
    wz_target: float           # rad/s, clipped, before the rate limit
    path: np.ndarray
    status: str                # ok | escaping | blocked | (caller's stop status)
    reason: str
    best: tuple[float, float, float] | None = None   # (step size m, bearing rad, end direction rad)
    cost: float = math.nan
    n_clear: int = 0           # candidates not discarded

    @property
    def moving(self) -> bool:
        return self.vx > 0.0


def hermite(p0: np.ndarray, m0: np.ndarray, p1: np.ndarray, m1: np.ndarray,
            t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite points and derivatives. Inputs (..., 2), ``t`` (T,) -> (..., T, 2) each."""
    t = t[:, None]
    t2, t3 = t * t, t * t * t
    h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + t, -2 * t3 + 3 * t2, t3 - t2
    d00, d10, d01, d11 = 6 * t2 - 6 * t, 3 * t2 - 4 * t + 1, -6 * t2 + 6 * t, 3 * t2 - 2 * t
    e = (slice(None),) * (p0.ndim - 1) + (None,)
    pts = h00 * p0[e] + h10 * m0[e] + h01 * p1[e] + h11 * m1[e]
    der = d00 * p0[e] + d10 * m0[e] + d01 * p1[e] + d11 * m1[e]
    return pts, der


class SplinePlanner:
    """Scores the candidate splines on a :class:`CostMapResult` and picks the best."""

    DENSE = 121  # spline parameter samples used to resample by arc length

    def __init__(self, cfg: PlannerConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else PlannerConfig()
        self.limiter = RateLimiter(self.cfg.wz_rate_limit)
        self.vx_limiter = RateLimiter(self.cfg.vx_rate_limit)
        self.last_stamp: float | None = None
        self._build()

    # -- candidates (robot frame) -----------------------------------------------------------
    def _build(self) -> None:
        c = self.cfg
        steps = np.asarray(c.step_sizes, dtype=float)
        bear = np.linspace(-c.heading_span, c.heading_span, c.n_headings) if c.n_headings > 1 else np.zeros(1)
        ends = (np.linspace(-c.end_direction_span, c.end_direction_span, c.n_end_directions)
                if c.n_end_directions > 1 else np.zeros(1))
        L, B, E = (a.ravel() for a in np.meshgrid(steps, bear, ends, indexing="ij"))
        self.params = np.stack([L, B, E], axis=1)              # (C, 3)
        n = len(L)
        zeros = np.zeros((n, 2))
        m0 = np.stack([L, np.zeros(n)], axis=1)
        p1 = np.stack([L * np.cos(B), L * np.sin(B)], axis=1)
        m1 = np.stack([L * np.cos(B + E), L * np.sin(B + E)], axis=1)
        t = np.linspace(0.0, 1.0, self.DENSE)
        pts, der = hermite(zeros, m0, p1, m1, t)                 # (C, T, 2)
        seg = np.linalg.norm(np.diff(pts, axis=1), axis=2)
        s = np.concatenate([np.zeros((n, 1)), np.cumsum(seg, axis=1)], axis=1)   # (C, T)
        yaw = np.unwrap(np.arctan2(der[..., 1], der[..., 0]), axis=1)
        self.dense_xy, self.dense_yaw, self.dense_s = pts, yaw, s

        self.horizon = c.vx * c.horizon_s if c.vx > 0 else max(steps)
        k = max(int(round(self.horizon / c.sample_spacing)), 1)
        self.ds = self.horizon / k
        s_k = self.ds * np.arange(1, k + 1)                      # (K,)
        self.samples = np.empty((n, k, 2))
        for i in range(n):
            total = s[i, -1]
            inside = s_k <= total
            xi = np.interp(s_k[inside], s[i], pts[i, :, 0])
            yi = np.interp(s_k[inside], s[i], pts[i, :, 1])
            beyond = s_k[~inside] - total
            end_dir = B[i] + E[i]
            self.samples[i, inside, 0], self.samples[i, inside, 1] = xi, yi
            self.samples[i, ~inside, 0] = p1[i, 0] + beyond * math.cos(end_dir)
            self.samples[i, ~inside, 1] = p1[i, 1] + beyond * math.sin(end_dir)
        # Mean turn rate (rad/m) over the first wz_lookahead metres (straight extension: 0 turn).
        s1 = min(c.wz_lookahead, self.horizon)
        self.turn_rate = np.array([np.interp(min(s1, s[i, -1]), s[i], yaw[i]) / s1 for i in range(n)])

    # -- planning ---------------------------------------------------------------------------
    def _dt(self, stamp: float) -> float:
        dt = 1.0 / self.cfg.replan_hz if self.last_stamp is None else stamp - self.last_stamp
        self.last_stamp = stamp
        return min(max(dt, 0.0), 1.0)

    def stop(self, stamp: float, status: str, reason: str,
             pose: tuple[float, float, float] | None = None) -> PlanResult:
        """Stop: ``done`` and ``blind`` brake at ``vx_rate_limit``, any other status sets vx = 0 at once;
        wz ramps to 0."""
        dt = self._dt(stamp)
        wz = self.limiter.step(0.0, dt)
        if status in BRAKING_STOPS:
            vx = self.vx_limiter.step(0.0, dt)
        else:
            vx = 0.0
            self.vx_limiter.reset(0.0)
        path = np.array([pose], dtype=float) if pose is not None else np.zeros((0, 3))
        return PlanResult(stamp, vx, wz, 0.0, path, status, reason)

    def plan(self, costmap: CostMapResult, pose: tuple[float, float, float], stamp: float) -> PlanResult:
        """Best candidate from ``pose`` = (x m, y m, yaw rad) in ``odom`` at ``stamp`` (s)."""
        c = self.cfg
        x, y, yaw = (float(v) for v in pose)
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            return self.stop(stamp, "bad_pose", "non-finite robot pose: stopping")
        cy, sy = math.cos(yaw), math.sin(yaw)
        lx, ly = self.samples[..., 0], self.samples[..., 1]
        wx = x + cy * lx - sy * ly
        wy = y + sy * lx + cy * ly
        cost = costmap.sample(wx, wy)                                  # (C, K)
        blocked = costmap.is_blocked(wx, wy)
        start_blocked = bool(costmap.is_blocked(np.array([x]), np.array([y]))[0])
        discard = blocked[:, -1] if start_blocked else blocked.any(axis=1)
        total = cost.sum(axis=1) * self.ds + c.terminal_weight * cost[:, -1]
        n_clear = int((~discard).sum())
        if n_clear == 0:
            return self.stop(stamp, "blocked", f"all {len(total)} candidates hit an obstacle: stopping",
                             (x, y, yaw))
        total = np.where(discard, np.inf, total)
        best = int(np.argmin(total))
        dt = self._dt(stamp)
        vx = self.vx_limiter.step(c.vx, dt)
        wz_target = float(np.clip(c.vx * self.turn_rate[best], -c.wz_max, c.wz_max))
        wz = self.limiter.step(wz_target, dt)
        idx = np.linspace(0, self.DENSE - 1, c.path_points).round().astype(int)
        px, py = self.dense_xy[best, idx, 0], self.dense_xy[best, idx, 1]
        path = np.stack([x + cy * px - sy * py, y + sy * px + cy * py, yaw + self.dense_yaw[best, idx]], axis=1)
        status = "escaping" if start_blocked else "ok"
        L, b, e = (float(v) for v in self.params[best])
        reason = (f"best of {n_clear}/{len(total)}: step {L:.2f} m, bearing {b:+.2f}, end {e:+.2f} rad, "
                  f"cost {total[best]:.2f}" + ("; robot inside an inflated obstacle" if start_blocked else ""))
        return PlanResult(stamp, vx, wz, wz_target, path, status, reason, (L, b, e), float(total[best]), n_clear)
