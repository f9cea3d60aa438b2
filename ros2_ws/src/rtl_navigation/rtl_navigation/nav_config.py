"""Parameters of the navigation layer (``config/navigation.yaml``), as typed dataclasses (ROS-free).

Units: m, s, rad, rad/s. Frames: every position is in ``odom`` (world, z up).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rtl_common.config import load_yaml, spec

CONFIG = Path(__file__).with_name("config") / "navigation.yaml"
_XY = dict(ge=-1000.0, le=1000.0, length=2)


@dataclass
class MapConfig:
    """BEV height grid and occupancy (see :mod:`rtl_navigation.bev_map`)."""

    resolution: float = spec(0.05, ge=0.01, le=1.0, doc="cell side, m")
    x_range: list[float] = spec([-2.0, 15.0], **_XY, doc="window extent along x, m (odom)")
    y_range: list[float] = spec([-4.0, 4.0], **_XY, doc="window extent along y, m (odom)")
    follow_robot: bool = spec(False, doc="rolling window: shift it to keep the robot away from its edges")
    recenter_margin: float = spec(2.0, ge=0.0, le=100.0,
                                  doc="follow_robot: shift when the robot is this close to an edge, m")
    body_clearance: float = spec(0.12, gt=0.0, le=2.0,
                                 doc="a cell higher than this above the local ground is an obstacle, m")
    ground_window: float = spec(1.0, gt=0.0, le=10.0,
                                doc="side of the square window whose lowest known cell is the local ground, m")
    inflation_radius: float = spec(0.20, ge=0.0, le=2.0, doc="obstacles grown by this (robot half width), m")
    min_points_per_cell: int = spec(1, ge=1, le=1000, doc="points needed before a cell counts as known")
    max_age_s: float = spec(0.5, gt=0.0, le=10.0, doc="a cloud older than this is not fused, s")
    future_tolerance_s: float = spec(0.1, ge=0.0, le=1.0, doc="a cloud stamped later than now + this is not fused, s")
    blind_after_s: float = spec(1.0, ge=0.0, le=60.0,
                                doc="stop (status 'blind') once the newest fused cloud is older than this; 0 = never, s")

    def validate(self) -> None:
        for name in ("x_range", "y_range"):
            lo, hi = getattr(self, name)
            if hi - lo < 4 * self.resolution:
                raise ValueError(f"{name}: must span at least 4 cells (got [{lo}, {hi}])")


@dataclass
class CostMapConfig:
    """Fast Marching cost map (see :mod:`rtl_navigation.costmap`)."""

    unknown_mode: str = spec("optimistic", choices=("optimistic", "pessimistic"),
                             doc="unknown cells: optimistic = free; pessimistic = slow (unknown_speed) or blocked")
    unknown_speed: float = spec(0.25, ge=0.0, le=1.0,
                                doc="pessimistic: relative speed through unknown cells (0 = impassable)")
    proximity_weight: float = spec(1.0, ge=0.0, le=100.0, doc="cost added at an obstacle's edge, m-equivalent")
    proximity_radius: float = spec(0.5, gt=0.0, le=10.0, doc="obstacle term fades to 0 at this distance, m")
    obstacle_cost: float = spec(100.0, gt=0.0, le=1e6,
                                doc="added above the largest distance for occupied/unreachable cells")
    goal_radius: float = spec(0.1, gt=0.0, le=5.0, doc="the front starts on a circle of this radius, m")
    goal_snap_radius: float = spec(0.5, ge=0.0, le=10.0,
                                   doc="a goal inside an obstacle moves to the nearest free cell within this, m")
    robot_snap_radius: float = spec(0.5, ge=0.0, le=10.0,
                                    doc="a robot in an inflated obstacle is reachable if a reachable cell is this close, m")
    band_margin: float = spec(1.0, ge=0.0, le=100.0,
                              doc="march only to the robot's distance + the planner's reach + 2 x this, m (0: whole grid)")


@dataclass
class PlannerConfig:
    """Candidate-spline planner (REFERENCE §6, see :mod:`rtl_navigation.planner`)."""

    step_sizes: list[float] = spec([0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5, 1.7, 1.9, 2.1], gt=0.0, le=20.0,
                                   doc="spline end distances, m")
    heading_span: float = spec(0.5, ge=0.0, le=3.14, doc="end-point bearings in [-span, span], rad")
    n_headings: int = spec(5, ge=1, le=51)
    end_direction_span: float = spec(0.2, ge=0.0, le=3.14, doc="end tangent relative to the bearing, rad")
    n_end_directions: int = spec(5, ge=1, le=51)
    vx: float = spec(0.4, ge=0.0, le=2.0, doc="forward speed reference, m/s")
    vx_rate_limit: float = spec(0.5, gt=0.0, le=100.0,
                                doc="max |d vx / dt| when starting and when braking at the goal, m/s^2")
    horizon_s: float = spec(1.5, gt=0.0, le=20.0, doc="cost summed over this much travel at vx, s")
    sample_spacing: float = spec(0.05, gt=0.0, le=1.0, doc="arc length between cost samples, m")
    terminal_weight: float = spec(1.0, ge=0.0, le=1000.0, doc="weight of the cost at the horizon's end")
    wz_lookahead: float = spec(0.2, gt=0.0, le=5.0, doc="wz = vx * heading change over this arc length / it, m")
    wz_max: float = spec(0.7, gt=0.0, le=5.0, doc="|wz| clip, rad/s")
    wz_rate_limit: float = spec(1.0, gt=0.0, le=100.0, doc="max |d wz / dt|, rad/s^2")
    replan_hz: float = spec(5.0, gt=0.0, le=100.0, doc="re-planning rate (the node's timer), Hz")
    path_points: int = spec(30, ge=2, le=1000, doc="poses in the returned path")


@dataclass
class WaypointConfig:
    """The course (see :mod:`rtl_navigation.waypoints`)."""

    waypoints: list[list[float]] = spec([[3.0, 1.3], [6.0, -0.65], [9.0, -1.8], [12.0, 0.5]],
                                        ge=-1000.0, le=1000.0, doc="[[x, y], ...], odom, m")
    reach_radius: float = spec(0.5, gt=0.0, le=10.0, doc="a waypoint is reached within this distance, m")
    skip_unreachable_after_s: float = spec(0.0, ge=0.0, le=3600.0,
                                           doc="skip a waypoint unreachable this long (0 = never: stop and report), s")

    def validate(self) -> None:
        if not self.waypoints:
            raise ValueError("waypoints: must hold at least one [x, y]")
        for i, wp in enumerate(self.waypoints):
            if len(wp) != 2:
                raise ValueError(f"waypoints[{i}]: must be [x, y] (got {len(wp)} items)")


@dataclass
class NavigationConfig:
    map: MapConfig = field(default_factory=MapConfig)
    costmap: CostMapConfig = field(default_factory=CostMapConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    waypoints: WaypointConfig = field(default_factory=WaypointConfig)


def load_navigation_config(path: str | Path | None = None, overrides: dict | None = None) -> NavigationConfig:
    """Load ``config/navigation.yaml`` (or ``path``) with optional nested overrides."""
    return load_yaml(NavigationConfig, path or CONFIG, overrides)
