"""Sensing node: the state estimator and the point cloud in the world frame.

Subscribes `/imu` (prediction), `/joint_states` + `/foot_contacts` (gathered by stamp: the leg
correction), `/nav/reference` (the desired state), `/camera/points`. Publishes, once per joint
state (the control rate) and stamped like it, `/state/odom` (nav_msgs/Odometry in `odom`;
x, y integrated, **z = estimated height above the ground** under the robot; twist in `base_link`;
pose covariance entry 21, the roll variance, is -1 while the attitude is stale: no IMU sample for
the estimator's ``imu_timeout_s``)
and `/state/error` (rtl_interfaces/TrackingError: s, s_d, e = s - s_d; without a reference the
desired vx is ``default_vx``, ramped in over the first ``default_vx_ramp_s`` s of sim time, exactly
as the leg controller does); and per cloud `/sensing/points_world` (frame `odom`, cropped and
voxel-downsampled; empty when the cloud was rejected, e.g. with the base tilted too far).

What a tick's correction, error and cloud use does not depend on the order DDS delivers the topics in
(so that lockstep runs repeat exactly, and equal the fast loop):
- the correction at tick ``t`` waits for the IMU sample stamped ``t`` while the IMU is live (a sample
  within the last two ticks), at most ``imu_wait_s`` (0.05 s, or 1 s with ``mode: lockstep``;
  ``imu_hz`` should be a multiple of the control rate);
- the error at tick ``t`` uses the reference stamped at the previous tick, waited for at most
  ``reference_wait_s`` (0, or 0.5 s with ``mode: lockstep``: well within the bridge's 1 s, as a dead
  navigation node costs one such wait) while the reference is live (one within
  the last two ticks; at the second tick, while anyone publishes `/nav/reference`);
- a cloud stamped ``t`` is put in the world frame with the estimate corrected at ``t`` (as the fast loop
  does), not with one the IMU samples of later physics steps have moved on: an early cloud is held until
  that tick's correction (a newer cloud releases it with the estimate of the moment), a late one gets
  the estimate kept from its tick.
Each wait that runs out is counted and logged (at most once a second).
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
from rtl_common.throttle import WarningThrottle  # noqa: E402
from rtl_common.tracking import DefaultReference  # noqa: E402
from rtl_interfaces.msg import FootContacts, TrackingError  # noqa: E402
from rtl_sensing.cloud import CloudProcessor, load_cloud_config  # noqa: E402
from rtl_sensing.estimator import StateEstimator, load_estimator_config  # noqa: E402
from rtl_sim_bridge.go2_model import JOINT_NAMES  # noqa: E402

QOS = graph_qos()
KEPT_ESTIMATES_S = 0.5     # sim s of per-tick estimates kept for clouds that come after later IMU samples


class SensingNode(Node):
    def __init__(self) -> None:
        super().__init__("sensing")
        est_path = self.declare_parameter("estimator_config", "").value
        cloud_path = self.declare_parameter("cloud_config", "").value
        self.default_ref = DefaultReference(float(self.declare_parameter("default_vx", 0.4).value),
                                            float(self.declare_parameter("default_wz", 0.0).value),
                                            float(self.declare_parameter("default_vx_ramp_s", 1.0).value))
        self.period = float(self.declare_parameter("control_period", 0.02).value)
        # Wall seconds to wait, at a tick, for its IMU sample and for the previous tick's reference
        # (module docstring): long in lockstep, where the run must not depend on the machine's load.
        lockstep = self.declare_parameter("mode", "realtime").value == "lockstep"
        self.imu_wait_s = float(self.declare_parameter("imu_wait_s", 1.0 if lockstep else 0.05).value)
        self.reference_wait_s = float(self.declare_parameter("reference_wait_s", 0.5 if lockstep else 0.0).value)
        self._imu_t = -float("inf")                          # stamp of the last IMU sample predicted
        self._pending: tuple[float, float] | None = None     # (tick waiting for an input, wall time)
        self._first_t: float | None = None                   # the first tick this node saw (sim s)
        self._corrected_t = -float("inf")                    # the last tick handled (sim s)
        self._held_cloud: PointCloud2 | None = None          # a cloud waiting for its tick's correction
        self._tick_estimates: dict[float, Any] = {}          # the estimate right after each recent correction
        self.expired_waits = {"imu": 0, "reference": 0}      # waits that ran out, per input
        self.estimator = StateEstimator(load_estimator_config(est_path or None))
        self.cloud = CloudProcessor(load_cloud_config(cloud_path or None))
        self.gate = TickGate(["joints", "contacts"], optional=["reference"])
        self._warn = WarningThrottle(self.get_logger().warning)   # once a second per kind
        self.pub_odom = self.create_publisher(Odometry, "/state/odom", QOS)
        self.pub_error = self.create_publisher(TrackingError, "/state/error", QOS)
        self.pub_points = self.create_publisher(PointCloud2, "/sensing/points_world", QOS)
        self.create_subscription(Imu, "/imu", self.on_imu, QOS)
        self.create_subscription(JointState, "/joint_states", self._gather("joints"), QOS)
        self.create_subscription(FootContacts, "/foot_contacts", self._gather("contacts"), QOS)
        self.create_subscription(TwistStamped, "/nav/reference", self._gather("reference"), QOS)
        self.create_subscription(PointCloud2, "/camera/points", self.on_cloud, QOS)
        waits = [w for w in (self.imu_wait_s, self.reference_wait_s) if w > 0.0]
        if waits:
            self.create_timer(min(0.01, min(waits) / 2), self._on_wait_timer)

    def on_imu(self, msg: Imu) -> None:
        o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        stamp = seconds_of(msg.header.stamp)
        if not self.estimator.predict(stamp, (o.w, o.x, o.y, o.z), (g.x, g.y, g.z), (a.x, a.y, a.z)):
            self._warn(f"IMU sample skipped: {self.estimator.last_reason}", "imu")
        self._imu_t = max(self._imu_t, stamp)
        self._try_tick()

    def _gather(self, name: str):
        def callback(msg: Any) -> None:
            self.gate.put(name, seconds_of(msg.header.stamp), msg)
            self._try_tick()
        return callback

    def _missing(self, t: float) -> list[str]:
        """The inputs tick ``t`` still waits for: ``imu`` and/or ``reference`` (module docstring)."""
        missing = []
        if self.imu_wait_s > 0.0 and self._imu_t >= t - 2.0 * self.period - 1e-6 and self._imu_t < t - 1e-6:
            missing.append("imu")
        if self.reference_wait_s > 0.0 and self._first_t is not None and t > self._first_t + 1e-6:
            ref = self.gate.latest("reference")
            if ref is None:
                live = t <= self._first_t + self.period + 1e-6 and self.count_publishers("/nav/reference") > 0
            else:
                live = ref[0] >= t - 2.0 * self.period - 1e-6
            if live and (ref is None or ref[0] < t - self.period - 1e-6):
                missing.append("reference")
        return missing

    def _try_tick(self, force: bool = False) -> None:
        t = self.gate.ready()
        if t is None:
            self._pending = None
            return
        if self._first_t is None:
            self._first_t = t
        missing = self._missing(t)
        if missing and not force:
            if self._pending is None or abs(self._pending[0] - t) > 1e-6:
                self._pending = (t, time.monotonic())
            return
        for name in missing:
            self.expired_waits[name] += 1
        if missing:
            self._warn(f"t={t:.2f}: no {' and no '.join(missing)} for this tick within the wait "
                       f"(waits run out so far: {self.expired_waits}); going on with the inputs at hand", "wait")
        self._pending = None
        self.on_tick(t, self.gate.take(t))

    def _on_wait_timer(self) -> None:
        if self._pending is None:
            return
        t, since = self._pending
        waits = {"imu": self.imu_wait_s, "reference": self.reference_wait_s}
        if any(time.monotonic() - since > waits[name] for name in self._missing(t)):
            self._try_tick(force=True)

    def on_tick(self, t: float, inputs: dict[str, Any]) -> None:
        joints: JointState = inputs["joints"]
        contacts: FootContacts = inputs["contacts"]
        index = {name: i for i, name in enumerate(joints.name)}
        try:
            order = [index[n] for n in JOINT_NAMES]
        except KeyError as err:
            self._warn(f"joint state without {err}: correction skipped", "joints")
            return
        q = np.asarray(joints.position)[order]
        dq = np.asarray(joints.velocity)[order]
        if not self.estimator.correct(t, q, dq, list(contacts.in_contact)):
            self._warn(f"leg correction skipped: {self.estimator.last_reason}", "correction")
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
            self._warn(f"no IMU sample for {self.estimator.imu_age(t):.2f} s at t={t:.2f}: the attitude "
                       "is stale (flagged in /state/odom)", "attitude_stale")
        self.pub_odom.publish(odom)
        err = TrackingError(s=est.s.tolist(), s_d=s_d.tolist(), e=e.tolist())
        err.header.stamp = stamp_of(t)
        err.header.frame_id = "base_link"
        self.pub_error.publish(err)
        self._corrected_t = t
        self._tick_estimates[t] = est
        for old in [k for k in self._tick_estimates if k < t - KEPT_ESTIMATES_S]:
            del self._tick_estimates[old]
        held = self._held_cloud
        if held is not None and seconds_of(held.header.stamp) <= t + 1e-6:
            self._held_cloud = None
            self._process_cloud(held)

    def on_cloud(self, msg: PointCloud2) -> None:
        if self._held_cloud is not None:         # its tick never came: the estimate of the moment
            self._process_cloud(self._held_cloud)
            self._held_cloud = None
        if seconds_of(msg.header.stamp) > self._corrected_t + 1e-6:
            self._held_cloud = msg               # processed right after its tick's correction
        else:
            self._process_cloud(msg)

    def _process_cloud(self, msg: PointCloud2) -> None:
        stamp = seconds_of(msg.header.stamp)
        est = next((e for k, e in self._tick_estimates.items() if abs(k - stamp) < 1e-6), None)
        if est is None:
            est = self.estimator.estimate()
        res = self.cloud.process(cloud_to_points(msg), stamp, est.stamp, est.position, est.quat_wxyz)
        if not res.ok:
            self._warn(f"cloud at t={stamp:.2f} rejected ({res.status}): {res.reason}", "cloud")
        # a rejected cloud goes out empty: navigation, waiting for this tick's cloud, re-plans at once
        self.pub_points.publish(points_to_cloud(res.points if res.ok else np.zeros((0, 3)), stamp, "odom"))


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(SensingNode, args)
    except ConfigError as err:
        print(f"sensing: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
