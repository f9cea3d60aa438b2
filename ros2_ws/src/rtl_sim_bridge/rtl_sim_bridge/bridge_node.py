"""ROS 2 node around :class:`Simulator`: sim time, sensors out, motor commands in.

Publishes `/clock`, `/imu`, `/joint_states`, `/foot_contacts`, `/camera/points`,
`/sim/ground_truth/odom`, `/sim/ground_truth/tf` (privileged), `/sim/status`; subscribes
`/joint_commands`; services `/sim/reset`, `/sim/pause`, `/sim/step`.

ROS parameters: ``config`` (bridge YAML path, default the package's `config/bridge.yaml`),
``world``, ``seed``, ``mode``, and ``overrides`` (a YAML mapping merged over the file, e.g.
``{camera_enabled: false, rates: {imu_hz: 250}}``); every value is validated at start.

Modes: ``realtime`` advances one control period per wall-clock period; ``lockstep`` advances one
control period as soon as the command stamped for the current period has arrived (or after
``lockstep_timeout_s`` of wall time without one), so the graph sets the pace.
"""
from __future__ import annotations

import time

from rtl_common.dds import confine

confine()

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import TransformStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState, PointCloud2, PointField  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402

from rtl_common.config import ConfigError, overrides_parameter  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import odometry, seconds_of, stamp_of  # noqa: E402
from rtl_common.throttle import WarningThrottle  # noqa: E402
from rtl_interfaces.msg import FootContacts, JointCommands, SimStatus  # noqa: E402
from rtl_interfaces.srv import ResetSim, StepSim  # noqa: E402
from rtl_sim_bridge.go2_model import JOINT_NAMES, LEG_NAMES  # noqa: E402
from rtl_sim_bridge.sim_config import load_sim_config  # noqa: E402
from rtl_sim_bridge.simulator import Simulator  # noqa: E402

SENSOR_QOS = graph_qos()
POINT_FIELDS = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                for i, n in enumerate("xyz")]


class SimBridgeNode(Node):
    """The simulator as a ROS 2 node (see module docstring)."""

    def __init__(self) -> None:
        super().__init__("sim_bridge")
        config = self.declare_parameter("config", "").value
        overrides = overrides_parameter(str(self.declare_parameter("overrides", "").value))
        for key, default in (("world", ""), ("mode", ""), ("seed", -1)):
            value = self.declare_parameter(key, default).value
            if value not in ("", -1):
                overrides[key] = value
        self.cfg = load_sim_config(config or None, overrides)
        self.sim = Simulator(self.cfg)
        r = self.cfg.rates
        self.every = {name: self.sim._steps_for(hz) for name, hz in (
            ("imu", r.imu_hz), ("joints", r.joint_states_hz), ("contacts", r.foot_contacts_hz),
            ("truth", r.ground_truth_hz), ("status", r.status_hz),
            ("camera", self.cfg.camera.rate_hz))}

        self.pub_clock = self.create_publisher(Clock, "/clock", SENSOR_QOS)
        self.pub_imu = self.create_publisher(Imu, "/imu", SENSOR_QOS)
        self.pub_joints = self.create_publisher(JointState, "/joint_states", SENSOR_QOS)
        self.pub_contacts = self.create_publisher(FootContacts, "/foot_contacts", SENSOR_QOS)
        self.pub_points = self.create_publisher(PointCloud2, "/camera/points", SENSOR_QOS)
        self.pub_odom = self.create_publisher(Odometry, "/sim/ground_truth/odom", SENSOR_QOS)
        self.pub_tf = self.create_publisher(TransformStamped, "/sim/ground_truth/tf", SENSOR_QOS)
        self.pub_status = self.create_publisher(SimStatus, "/sim/status", SENSOR_QOS)
        self.create_subscription(JointCommands, "/joint_commands", self.on_command, SENSOR_QOS)
        self.create_service(ResetSim, "/sim/reset", self.on_reset)
        self.create_service(SetBool, "/sim/pause", self.on_pause)
        self.create_service(StepSim, "/sim/step", self.on_step)

        n = self.cfg.imu
        self._imu_cov = tuple(np.diag([std ** 2] * 3).ravel() for std in (
            n.orientation_noise_std, n.gyro_noise_std, n.acc_noise_std))
        self.paused = self.cfg.start_paused
        self._command_ready = False  # lockstep: a command for the current tick has arrived
        self.lockstep = self.cfg.mode == "lockstep"
        self._rtf = 0.0
        self._rtf_window = (time.monotonic(), self.sim.time)
        self._waiting_since = time.monotonic()
        self._warn = WarningThrottle(self.get_logger().warning)
        self.lockstep_timeouts = 0  # lockstep ticks advanced without a command (the run left lockstep)
        period = 1.0 / r.control_hz
        if self.lockstep:
            self.create_timer(min(0.05, self.cfg.lockstep_timeout_s / 4), self.on_lockstep_watchdog)
        else:
            self.create_timer(period, self.on_realtime_tick)
        if not self.paused:
            self.publish_tick()
        # Started paused, nothing is published until /sim/pause resumes: tick 0 then reaches every
        # node that is up by then, not a half-started graph (a command to a tick 0 seen by only some
        # nodes would be executed at the resume).
        self.get_logger().info(
            f"world '{self.cfg.world}' seed {self.sim.seed}, mode {self.cfg.mode}, "
            f"{1 / self.sim.dt:.0f} Hz physics, {r.control_hz:g} Hz control, "
            f"camera {'on' if self.sim.camera else 'off'} at {self.cfg.camera.rate_hz:g} Hz")

    # -- advancing -------------------------------------------------------------------------
    def advance(self, steps: int) -> None:
        """Step physics ``steps`` times, publishing each sensor when its period comes due."""
        for _ in range(steps):
            self.sim.step()
            n = self.sim.physics_steps
            if n % self.every["imu"] == 0:
                self.publish_imu()
            if n % self.sim.steps_per_tick == 0:
                self.publish_tick()

    def on_realtime_tick(self) -> None:
        if not self.paused:
            self.advance(self.sim.steps_per_tick)

    def on_lockstep_watchdog(self) -> None:
        if self.paused:
            self._waiting_since = time.monotonic()
        elif time.monotonic() - self._waiting_since > self.cfg.lockstep_timeout_s:
            self.lockstep_timeouts += 1
            self._warn(f"lockstep: no command for sim time {self.sim.time:.3f} s within lockstep_timeout_s "
                       f"{self.cfg.lockstep_timeout_s:g} s of wall time: advanced on the last one "
                       f"({self.lockstep_timeouts} such ticks so far)", "lockstep_timeout")
            self.advance(self.sim.steps_per_tick)

    # -- inputs ----------------------------------------------------------------------------
    def on_command(self, msg: JointCommands) -> None:
        stamp = seconds_of(msg.header.stamp)
        reason = self.sim.submit_command(msg.name, msg.q, msg.dq, msg.kp, msg.kd, msg.tau_ff, stamp)
        if reason:
            self._warn(f"rejected /joint_commands ({self.sim.rejected_commands} so far): {reason}", "rejected")
            return
        if self.lockstep and stamp >= self.sim.time - 0.5 * self.sim.dt:
            self._command_ready = True
            if not self.paused:
                self.advance(self.sim.steps_per_tick)

    def on_reset(self, req: ResetSim.Request, res: ResetSim.Response) -> ResetSim.Response:
        try:
            self.sim.reset(int(req.seed) if req.use_seed else None)
        except (ConfigError, ValueError) as err:
            res.success, res.message = False, str(err)
            return res
        self.publish_tick()
        res.success, res.message = True, f"reset, world seed {self.sim.seed}"
        return res

    def on_pause(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        resumed = self.paused and not req.data
        if bool(req.data) != self.paused:
            self.get_logger().warning(f"{'paused' if req.data else 'resumed'} at sim time {self.sim.time:.3f} s"
                                      " (/sim/pause)")
        self.paused = bool(req.data)
        if resumed and self.lockstep:
            # Advance on a command that arrived while paused, else offer this tick's state again.
            if self._command_ready:
                self.advance(self.sim.steps_per_tick)
            else:
                self.publish_tick()
        res.success, res.message = True, "paused" if self.paused else "running"
        return res

    def on_step(self, req: StepSim.Request, res: StepSim.Response) -> StepSim.Response:
        if not self.paused:
            res.success, res.message = False, "pause the simulation first (/sim/pause)"
        else:
            self.advance(int(req.steps))
            res.success, res.message = True, f"stepped {req.steps}"
        res.physics_steps = self.sim.physics_steps
        return res

    # -- outputs ---------------------------------------------------------------------------
    def publish_tick(self) -> None:
        """Everything due at a control-tick boundary; the clock first."""
        sim, n = self.sim, self.sim.physics_steps
        stamp = stamp_of(sim.time)
        self.pub_clock.publish(Clock(clock=stamp))
        if n % self.every["truth"] == 0:
            self.publish_truth(stamp)
        if n % self.every["contacts"] == 0:
            self.publish_contacts(stamp)
        if n % self.every["joints"] == 0:
            self.publish_joints(stamp)
        if sim.camera is not None and n % self.every["camera"] == 0:
            self.publish_points(stamp)
        if n % self.every["status"] == 0:
            self.publish_status(stamp)
        self._waiting_since = time.monotonic()
        self._command_ready = False

    def publish_imu(self) -> None:
        r = self.sim.imu()
        msg = Imu()
        msg.header.stamp = stamp_of(r.stamp)
        msg.header.frame_id = "imu_link"
        w, x, y, z = r.quat_wxyz
        msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z = w, x, y, z
        msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = r.gyro
        msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = r.acc
        msg.orientation_covariance, msg.angular_velocity_covariance, msg.linear_acceleration_covariance = \
            self._imu_cov
        self.pub_imu.publish(msg)

    def publish_joints(self, stamp: Time) -> None:
        q, dq, tau = self.sim.joint_state()
        msg = JointState(name=list(JOINT_NAMES), position=q.tolist(), velocity=dq.tolist(), effort=tau.tolist())
        msg.header.stamp = stamp
        self.pub_joints.publish(msg)

    def publish_contacts(self, stamp: Time) -> None:
        flags, force = self.sim.foot_contacts()
        msg = FootContacts(names=list(LEG_NAMES), in_contact=[bool(f) for f in flags],
                           normal_force=force.tolist())
        msg.header.stamp = stamp
        self.pub_contacts.publish(msg)

    def publish_points(self, stamp: Time) -> None:
        pts = self.sim.camera_points()
        msg = PointCloud2(height=1, width=len(pts), fields=POINT_FIELDS, is_bigendian=False,
                          point_step=12, row_step=12 * len(pts), is_dense=True)
        msg.header.stamp = stamp
        msg.header.frame_id = "camera_optical_frame"
        msg.data = pts.astype(np.float32).tobytes()
        self.pub_points.publish(msg)

    def publish_truth(self, stamp: Time) -> None:
        gt = self.sim.ground_truth()
        odom = odometry(gt.stamp, gt.pos, gt.quat_wxyz, gt.lin_vel_world, gt.ang_vel_body)
        self.pub_odom.publish(odom)
        tf = TransformStamped()
        tf.header = odom.header
        tf.child_frame_id = "base_link"
        tr = tf.transform.translation
        tr.x, tr.y, tr.z = gt.pos
        tf.transform.rotation = odom.pose.pose.orientation
        self.pub_tf.publish(tf)

    def publish_status(self, stamp: Time) -> None:
        now = time.monotonic()
        t0, s0 = self._rtf_window
        if now - t0 >= 0.5:
            self._rtf = (self.sim.time - s0) / (now - t0)
            self._rtf_window = (now, self.sim.time)
        msg = SimStatus(mode=self.cfg.mode, paused=self.paused, real_time_factor=float(self._rtf),
                        physics_steps=self.sim.physics_steps, rejected_commands=self.sim.rejected_commands,
                        damping=bool(self.sim.damping), last_reject_reason=self.sim.last_reject_reason,
                        lockstep_timeouts=self.lockstep_timeouts)
        msg.header.stamp = stamp
        self.pub_status.publish(msg)


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(SimBridgeNode, args)
    except ConfigError as err:
        print(f"sim_bridge: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
