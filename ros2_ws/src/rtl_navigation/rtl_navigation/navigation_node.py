"""Navigation node: BEV map, occupancy, Fast-Marching cost map, spline planner, waypoints.

Subscribes `/sensing/points_world` (fused into the map) and `/state/odom` (the pose). Re-plans
every estimate that is at least 1 / ``planner.replan_hz`` of sim time after the previous plan
(so the rate follows sim time, also in lockstep) and publishes `/nav/reference`
(TwistStamped: vx, wz), `/nav/path`, `/nav/status`; `/nav/occupancy` and `/nav/costmap`
(nav_msgs/OccupancyGrid, frame `odom`) at ``map_publish_hz``. The waypoints come from the world
file (``world`` parameter), so the course and the world cannot disagree.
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
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.geometry import quat_to_rpy  # noqa: E402
from rtl_common.ros import run_node  # noqa: E402
from rtl_common.ros_convert import cloud_to_points, odom_arrays, seconds_of, stamp_of  # noqa: E402
from rtl_interfaces.msg import NavStatus  # noqa: E402
from rtl_navigation.bev_map import OccupancyGridData  # noqa: E402
from rtl_navigation.nav_config import load_navigation_config  # noqa: E402
from rtl_navigation.navigator import Navigator  # noqa: E402
from rtl_sim_bridge.world import load_world_config  # noqa: E402

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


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
        self._last_log = -1e9
        self.pub_ref = self.create_publisher(TwistStamped, "/nav/reference", QOS)
        self.pub_path = self.create_publisher(Path, "/nav/path", QOS)
        self.pub_status = self.create_publisher(NavStatus, "/nav/status", QOS)
        self.pub_occ = self.create_publisher(OccupancyGrid, "/nav/occupancy", QOS)
        self.pub_cost = self.create_publisher(OccupancyGrid, "/nav/costmap", QOS)
        self.create_subscription(PointCloud2, "/sensing/points_world", self.on_cloud, QOS)
        self.create_subscription(Odometry, "/state/odom", self.on_odom, QOS)
        self.create_subscription(Clock, "/clock", self.on_clock, QOS)
        self._now = 0.0  # sim time: the newest of /clock and the estimate
        self.get_logger().info(f"course of {len(self.cfg.waypoints.waypoints)} waypoints from world '{world}', "
                               f"re-planning at {self.cfg.planner.replan_hz:g} Hz of sim time")

    def on_clock(self, msg: Clock) -> None:
        self._now = max(self._now, seconds_of(msg.clock))

    def on_cloud(self, msg: PointCloud2) -> None:
        upd = self.nav.add_cloud(cloud_to_points(msg), seconds_of(msg.header.stamp), self._now)
        if getattr(upd, "status", "ok") != "ok":
            self._log(f"cloud not fused ({upd.status}): {getattr(upd, 'reason', '')}; keeping the last map")

    def _log(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_log > 1.0:
            self._last_log = now
            self.get_logger().warning(text)

    def on_odom(self, msg: Odometry) -> None:
        t = seconds_of(msg.header.stamp)
        self._now = max(self._now, t)
        if t < self._last_plan + self.period - 1e-6:
            return
        self._last_plan = t
        pos, quat, _, _ = odom_arrays(msg)
        yaw = float(quat_to_rpy(quat)[2])
        step = self.nav.step(t, (float(pos[0]), float(pos[1]), yaw))
        plan, prog = step.plan, step.progress
        ref = TwistStamped()
        ref.header.stamp = msg.header.stamp
        ref.header.frame_id = "base_link"
        ref.twist.linear.x, ref.twist.angular.z = float(plan.vx), float(plan.wz)
        self.pub_ref.publish(ref)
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
