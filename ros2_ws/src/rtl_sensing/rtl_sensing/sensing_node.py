"""Sensing node: the state estimator and the point cloud in the world frame.

Subscribes `/imu` (prediction), `/joint_states` + `/foot_contacts` (gathered by stamp: the leg
correction, made once the IMU sample of the same stamp is in while the IMU is live, waiting at most
``imu_wait_s``: 0.05 s, or 1 s with ``mode: lockstep``; ``imu_hz`` should be a multiple of the
control rate), `/nav/reference` (the desired state), `/camera/points`. Publishes, once per joint
state (the control rate) and stamped like it, `/state/odom` (nav_msgs/Odometry in `odom`;
x, y integrated, **z = estimated height above the ground** under the robot; twist in `base_link`;
pose covariance entry 21, the roll variance, is -1 while the attitude is stale: no IMU sample for
the estimator's ``imu_timeout_s``)
and `/state/error` (rtl_interfaces/TrackingError: s, s_d, e = s - s_d; without a reference the
desired vx is ``default_vx``, ramped in over the first ``default_vx_ramp_s`` s of sim time, exactly
as the leg controller does); and per cloud
`/sensing/points_world` (frame `odom`, cropped and voxel-downsampled).
"""
from __future__ import annotations

import time
from typing import Any

from rtl_common.dds import confine

confine()

import numpy as np  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import Imu, JointState, PointCloud2  # noqa: E402

from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import (ATTITUDE_STALE_INDEX, cloud_to_points, odometry, points_to_cloud,  # noqa: E402
                                    seconds_of, stamp_of)
from rtl_common.sync import TickGate  # noqa: E402
from rtl_common.tracking import DefaultReference  # noqa: E402
from rtl_interfaces.msg import FootContacts, TrackingError  # noqa: E402
from rtl_sensing.cloud import CloudProcessor, load_cloud_config  # noqa: E402
from rtl_sensing.estimator import StateEstimator, load_estimator_config  # noqa: E402
from rtl_sim_bridge.go2_model import JOINT_NAMES  # noqa: E402

QOS = graph_qos()


class SensingNode(Node):
    def __init__(self) -> None:
        super().__init__("sensing")
        est_path = self.declare_parameter("estimator_config", "").value
        cloud_path = self.declare_parameter("cloud_config", "").value
        self.default_ref = DefaultReference(float(self.declare_parameter("default_vx", 0.4).value),
                                            float(self.declare_parameter("default_wz", 0.0).value),
                                            float(self.declare_parameter("default_vx_ramp_s", 1.0).value))
        self.period = float(self.declare_parameter("control_period", 0.02).value)
        # Wall seconds to wait, at a tick, for the IMU sample stamped at that tick while the IMU is
        # live (one within the last two ticks): the correction then always follows the same
        # predictions, whatever order DDS delivers the topics in (lockstep runs repeat exactly).
        lockstep = self.declare_parameter("mode", "realtime").value == "lockstep"
        self.imu_wait_s = float(self.declare_parameter("imu_wait_s", 1.0 if lockstep else 0.05).value)
        self._imu_t = -float("inf")                          # stamp of the last IMU sample predicted
        self._pending: tuple[float, float] | None = None     # (tick waiting for the IMU, wall time)
        self.estimator = StateEstimator(load_estimator_config(est_path or None))
        self.cloud = CloudProcessor(load_cloud_config(cloud_path or None))
        self.gate = TickGate(["joints", "contacts"], optional=["reference"])
        self._last_log = -1e9
        self.pub_odom = self.create_publisher(Odometry, "/state/odom", QOS)
        self.pub_error = self.create_publisher(TrackingError, "/state/error", QOS)
        self.pub_points = self.create_publisher(PointCloud2, "/sensing/points_world", QOS)
        self.create_subscription(Imu, "/imu", self.on_imu, QOS)
        self.create_subscription(JointState, "/joint_states", self._gather("joints"), QOS)
        self.create_subscription(FootContacts, "/foot_contacts", self._gather("contacts"), QOS)
        self.create_subscription(TwistStamped, "/nav/reference", self._gather("reference"), QOS)
        self.create_subscription(PointCloud2, "/camera/points", self.on_cloud, QOS)
        if self.imu_wait_s > 0.0:
            self.create_timer(min(0.01, self.imu_wait_s / 2), self._on_wait_timer)

    def _log_throttled(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_log > 1.0:
            self._last_log = now
            self.get_logger().warning(text)

    def on_imu(self, msg: Imu) -> None:
        o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        stamp = seconds_of(msg.header.stamp)
        if not self.estimator.predict(stamp, (o.w, o.x, o.y, o.z), (g.x, g.y, g.z), (a.x, a.y, a.z)):
            self._log_throttled(f"IMU sample skipped: {self.estimator.last_reason}")
        self._imu_t = max(self._imu_t, stamp)
        self._try_tick()

    def _gather(self, name: str):
        def callback(msg: Any) -> None:
            self.gate.put(name, seconds_of(msg.header.stamp), msg)
            self._try_tick()
        return callback

    def _try_tick(self, force: bool = False) -> None:
        t = self.gate.ready()
        if t is None:
            self._pending = None
            return
        imu_live = self._imu_t >= t - 2.0 * self.period - 1e-6
        if not force and self.imu_wait_s > 0.0 and imu_live and self._imu_t < t - 1e-6:
            if self._pending is None or abs(self._pending[0] - t) > 1e-6:
                self._pending = (t, time.monotonic())
            return
        self._pending = None
        self.on_tick(t, self.gate.take(t))

    def _on_wait_timer(self) -> None:
        if self._pending is not None and time.monotonic() - self._pending[1] > self.imu_wait_s:
            self._try_tick(force=True)

    def on_tick(self, t: float, inputs: dict[str, Any]) -> None:
        joints: JointState = inputs["joints"]
        contacts: FootContacts = inputs["contacts"]
        index = {name: i for i, name in enumerate(joints.name)}
        try:
            order = [index[n] for n in JOINT_NAMES]
        except KeyError as err:
            self._log_throttled(f"joint state without {err}: correction skipped")
            return
        q = np.asarray(joints.position)[order]
        dq = np.asarray(joints.velocity)[order]
        if not self.estimator.correct(t, q, dq, list(contacts.in_contact)):
            self._log_throttled(f"leg correction skipped: {self.estimator.last_reason}")
        est = self.estimator.estimate()
        ref = inputs.get("reference")
        vx, wz = (ref.twist.linear.x, ref.twist.angular.z) if ref is not None else self.default_ref.at(t)
        e, s_d = est.error(vx, wz)
        odom = odometry(t, est.position, est.quat_wxyz, est.v_world, est.w_body)
        cov = np.zeros((6, 6))
        cov[:3, :3] = est.covariance[:3, :3]
        odom.twist.covariance = cov.ravel().tolist()
        if est.attitude_stale:               # orientation unknown (a negative variance), as sensor_msgs/Imu says it
            pose_cov = [0.0] * 36
            pose_cov[ATTITUDE_STALE_INDEX] = -1.0
            odom.pose.covariance = pose_cov
            self._log_throttled(f"no IMU sample for {self.estimator.imu_age(t):.2f} s at t={t:.2f}: the attitude "
                                "is stale (flagged in /state/odom)")
        self.pub_odom.publish(odom)
        err = TrackingError(s=est.s.tolist(), s_d=s_d.tolist(), e=e.tolist())
        err.header.stamp = stamp_of(t)
        err.header.frame_id = "base_link"
        self.pub_error.publish(err)

    def on_cloud(self, msg: PointCloud2) -> None:
        stamp = seconds_of(msg.header.stamp)
        est = self.estimator.estimate()
        res = self.cloud.process(cloud_to_points(msg), stamp, est.stamp, est.position, est.quat_wxyz)
        if not res.ok:
            self._log_throttled(f"cloud at t={stamp:.2f} rejected ({res.status}): {res.reason}")
            return
        self.pub_points.publish(points_to_cloud(res.points, stamp, "odom"))


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(SensingNode, args)
    except ConfigError as err:
        print(f"sensing: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
