"""Waypoint manager (ROS-free): the course's waypoints in order.

A waypoint is reached when the robot's (x, y) comes within ``reach_radius`` of it; then the next
one becomes current. After the last one :attr:`WaypointManager.done` is True and the velocity
reference must be zero. Waypoints are taken strictly in order (passing near a later one first
does not count).

Unreachable current waypoint (reported by the cost map): by default the manager keeps it and
the navigator stops and reports; with ``skip_unreachable_after_s > 0`` a waypoint that stays
unreachable that long is skipped (counted in ``skipped``, not in ``reached``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from rtl_navigation.nav_config import WaypointConfig


@dataclass
class Progress:
    """Course progress (for logging and a progress topic)."""

    index: int                 # current waypoint (== total when done)
    reached: int
    skipped: int
    total: int
    done: bool
    goal: tuple[float, float] | None
    distance: float            # m to the current waypoint (nan when done)
    unreachable: bool = False

    def __str__(self) -> str:
        if self.done:
            return f"done: {self.reached}/{self.total} reached, {self.skipped} skipped"
        g = self.goal
        return (f"waypoint {self.index + 1}/{self.total} ({g[0]:.2f}, {g[1]:.2f}) at {self.distance:.2f} m; "
                f"{self.reached} reached" + (", UNREACHABLE" if self.unreachable else ""))


class WaypointManager:
    def __init__(self, cfg: WaypointConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else WaypointConfig()
        self.waypoints = [(float(x), float(y)) for x, y in self.cfg.waypoints]
        self.reset()

    def reset(self) -> None:
        self.index = 0
        self.reached = 0
        self.skipped = 0
        self.reached_at: list[float] = []
        self._unreachable_since: float | None = None
        self._last_distance = math.nan

    @property
    def done(self) -> bool:
        return self.index >= len(self.waypoints)

    @property
    def current(self) -> tuple[float, float] | None:
        return None if self.done else self.waypoints[self.index]

    def update(self, x: float, y: float, stamp: float = 0.0) -> Progress:
        """Advance past the current waypoint if the robot at (x, y) m is within the radius."""
        if not self.done:
            gx, gy = self.waypoints[self.index]
            d = math.hypot(x - gx, y - gy)
            if d <= self.cfg.reach_radius:
                self.index += 1
                self.reached += 1
                self.reached_at.append(float(stamp))
                self._unreachable_since = None
                d = math.hypot(x - self.waypoints[self.index][0], y - self.waypoints[self.index][1]) \
                    if not self.done else math.nan
            self._last_distance = d
        return self.progress()

    def set_reachable(self, reachable: bool, stamp: float) -> bool:
        """Tell the manager whether the current waypoint is reachable; True if it was skipped."""
        if reachable or self.done:
            self._unreachable_since = None
            return False
        if self._unreachable_since is None:
            self._unreachable_since = float(stamp)
        limit = self.cfg.skip_unreachable_after_s
        if limit > 0.0 and stamp - self._unreachable_since >= limit:
            self.index += 1
            self.skipped += 1
            self._unreachable_since = None
            return True
        return False

    def progress(self) -> Progress:
        return Progress(self.index, self.reached, self.skipped, len(self.waypoints), self.done, self.current,
                        self._last_distance if not self.done else math.nan, self._unreachable_since is not None)
