"""Navigation node: BEV map, occupancy, Fast-Marching cost map, spline planner, waypoints.

Subscribes `/sensing/points_world` (fused into the map; an empty one, a cloud the sensing node
rejected, only says that the tick's cloud came) and `/state/odom` (the pose). Re-plans
every estimate that is at least 1 / ``planner.replan_hz`` of sim time after the previous plan
(so the rate follows sim time, also in lockstep), on the cloud of that very tick when one is due
(``cloud_period_s``; waited for up to ``cloud_wait_s`` of wall time: 0.2 s, or 0.5 s with
``mode: lockstep``, within the leg controller's 1 s wait for the reference; each wait that runs out
is counted and logged), so that a lockstep run is deterministic. Publishes `/nav/reference`
(TwistStamped: vx, wz; stamped with every estimate, the latest plan held between re-plans),
`/nav/path`, `/nav/status`; `/nav/occupancy` and `/nav/costmap` (nav_msgs/OccupancyGrid, frame
`odom`) at ``map_publish_hz``. The waypoints come from the world file (``world`` parameter), so the
course and the world cannot disagree.
"""
from __future__ import annotations

import math
import time

from rtl_common.dds import confine

confine()

import numpy as np  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry, Path  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.geometry import quat_to_rpy  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import cloud_to_points, odom_arrays, seconds_of, stamp_of  # noqa: E402
from rtl_common.throttle import WarningThrottle  # noqa: E402
from rtl_interfaces.msg import NavStatus  # noqa: E402
from rtl_navigation.bev_map import OccupancyGridData  # noqa: E402
from rtl_navigation.nav_config import load_navigation_config  # noqa: E402
from rtl_navigation.navigator import Navigator  # noqa: E402
from rtl_sim_bridge.world import load_world_config  # noqa: E402

QOS = graph_qos()


def grid_msg(grid: OccupancyGridData, t: float) -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = grid.frame_id
    msg.info.resolution = float(grid.resolution)
    msg.info.width, msg.info.height = grid.width, int(grid.data.shape[0])
    msg.info.origin.position.x, msg.info.origin.position.y = (float(v) for v in grid.origin)
    msg.info.origin.orientation.w = 1.0
    msg.data = grid.data.astype(np.int8).ravel().tolist()
    return msg


class NavigationNode(Node):
    def __init__(self) -> None:
        super().__init__("navigation")
        path = self.declare_parameter("config", "").value
        world = self.declare_parameter("world", "wild").value
        self.cfg = load_navigation_config(path or None)
        self.cfg.waypoints.waypoints = [list(w) for w in load_world_config(world).waypoints]
        self.map_period = 1.0 / float(self.declare_parameter("map_publish_hz", 1.0).value)
        self.nav = Navigator(self.cfg)
        self.period = 1.0 / self.cfg.planner.replan_hz
        self._last_plan = -math.inf
        self._last_map_pub = -math.inf
        self._last_status = ""
        self._warn = WarningThrottle(self.get_logger().warning)   # once a second per kind
        self.pub_ref = self.create_publisher(TwistStamped, "/nav/reference", QOS)
        self.pub_path = self.create_publisher(Path, "/nav/path", QOS)
        self.pub_status = self.create_publisher(NavStatus, "/nav/status", QOS)
        self.pub_occ = self.create_publisher(OccupancyGrid, "/nav/occupancy", QOS)
        self.pub_cost = self.create_publisher(OccupancyGrid, "/nav/costmap", QOS)
        self.create_subscription(PointCloud2, "/sensing/points_world", self.on_cloud, QOS)
        self.create_subscription(Odometry, "/state/odom", self.on_odom, QOS)
        self.create_subscription(Clock, "/clock", self.on_clock, QOS)
        self._now = 0.0  # sim time: the newest of /clock and the estimate
        self._ref = (0.0, 0.0)
        self._last_cloud = -math.inf
        self._waiting: tuple[Odometry, float] | None = None
        self.cloud_period = float(self.declare_parameter("cloud_period_s", 0.1).value)
        lockstep = self.declare_parameter("mode", "realtime").value == "lockstep"
        self.cloud_wait_s = float(self.declare_parameter("cloud_wait_s", 0.5 if lockstep else 0.2).value)
        self.expired_cloud_waits = 0
        self.create_timer(0.01, self._on_wait_timer)
        self.get_logger().info(f"course of {len(self.cfg.waypoints.waypoints)} waypoints from world '{world}', "
                               f"re-planning at {self.cfg.planner.replan_hz:g} Hz of sim time")

    def on_clock(self, msg: Clock) -> None:
        self._now = max(self._now, seconds_of(msg.clock))

    def on_cloud(self, msg: PointCloud2) -> None:
        stamp = seconds_of(msg.header.stamp)
        points = cloud_to_points(msg)
        # an empty cloud is one the sensing node rejected: nothing to fuse, but the tick's cloud is in
        upd = self.nav.add_cloud(points, stamp, max(self._now, stamp)) if len(points) else None
        self._last_cloud = max(self._last_cloud, stamp)
        if self._waiting is not None and stamp >= seconds_of(self._waiting[0].header.stamp) - 1e-6:
            msg_odom, self._waiting = self._waiting[0], None
            self._plan(msg_odom)
        if upd is not None and getattr(upd, "status", "ok") != "ok":
            self._warn(f"cloud not fused ({upd.status}): {getattr(upd, 'reason', '')}; keeping the last map", "fuse")

    def on_odom(self, msg: Odometry) -> None:
        t = seconds_of(msg.header.stamp)
        self._now = max(self._now, t)
        if t < self._last_plan + self.period - 1e-6:
            self._publish_reference(msg.header.stamp)
            return
        if self.cloud_period and self._last_cloud < t - 1e-6 and self._is_cloud_tick(t) and not self.nav.blind(t):
            # Plan on the cloud of this very tick (deterministic in lockstep): wait for it briefly.
            self._waiting = (msg, time.monotonic())
            return
        self._plan(msg)

    def _is_cloud_tick(self, t: float) -> bool:
        k = t / self.cloud_period
        return abs(k - round(k)) < 1e-6

    def _on_wait_timer(self) -> None:
        if self._waiting is not None and time.monotonic() - self._waiting[1] > self.cloud_wait_s:
            msg, self._waiting = self._waiting[0], None
            self.expired_cloud_waits += 1
            self._warn(f"no cloud for t={seconds_of(msg.header.stamp):.2f} within {self.cloud_wait_s:g} s: "
                       f"planning on the last map ({self.expired_cloud_waits} such plans so far)", "cloud_wait")
            self._plan(msg)

    def _publish_reference(self, stamp) -> None:  # noqa: ANN001
        """The current reference, stamped with this tick (every estimate: the leg controller gates on it)."""
        ref = TwistStamped()
        ref.header.stamp = stamp
        ref.header.frame_id = "base_link"
        ref.twist.linear.x, ref.twist.angular.z = self._ref
        self.pub_ref.publish(ref)

    def _plan(self, msg: Odometry) -> None:
        t = seconds_of(msg.header.stamp)
        self._last_plan = t
        pos, quat, _, _ = odom_arrays(msg)
        yaw = float(quat_to_rpy(quat)[2])
        step = self.nav.step(t, (float(pos[0]), float(pos[1]), yaw))
        plan, prog = step.plan, step.progress
        self._ref = (float(plan.vx), float(plan.wz))
        self._publish_reference(msg.header.stamp)
        path = Path()
        path.header.stamp, path.header.frame_id = msg.header.stamp, "odom"
        for x, y, th in np.asarray(plan.path).reshape(-1, 3):
            pose = PoseStamped()
            pose.header = path.header
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.w, pose.pose.orientation.z = math.cos(th / 2), math.sin(th / 2)
            path.poses.append(pose)
        self.pub_path.publish(path)
        status = NavStatus(waypoint_index=prog.index, reached=prog.reached, total=prog.total, done=prog.done,
                           status=step.status, reason=step.reason,
                           distance_to_goal=float(prog.distance) if prog.goal is not None else 0.0)
        if prog.goal is not None:
            status.goal_x, status.goal_y = (float(v) for v in prog.goal)
        status.header.stamp = msg.header.stamp
        self.pub_status.publish(status)
        if step.status not in ("ok",) and step.status != self._last_status:
            self.get_logger().warning(f"navigation {step.status}: {step.reason}")
        self._last_status = step.status
        if t >= self._last_map_pub + self.map_period:
            self._last_map_pub = t
            self.pub_occ.publish(grid_msg(self.nav.map.occupancy(), t))
            if step.costmap is not None:
                self.pub_cost.publish(grid_msg(step.costmap.to_occupancy_grid(), t))


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(NavigationNode, args)
    except ConfigError as err:
        print(f"navigation: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
