"""Leg controller node: the applied action (desired CoM acceleration) -> `/joint_commands`.

Each control tick it gathers, by stamp, `/joint_states`, `/foot_contacts` and the robot state
(``state_topic``: `/state/odom` from the estimator by default; `/sim/ground_truth/odom` only as
a privileged stand-in before the estimator runs), plus the action on `/locomotion/action`
(``action_source: topic``) or the model acceleration (``action_source: model``), and the velocity
reference on `/nav/reference` (``default_vx``/``default_wz`` until one arrives; ``default_vx`` ramps in
over the first ``default_vx_ramp_s`` s of sim time). It publishes
`/joint_commands` stamped with the tick, `/locomotion/achieved_action` (what the stance QP could
realise), `/locomotion/model_action`, and `/locomotion/leg_controller/diagnostics`.

A non-finite, wrongly shaped, out-of-set, missing or stale action is never executed: the model
acceleration is used instead and the reason is reported in the diagnostics and logged. A tick whose
state estimate does not come within ``state_wait_s`` (a stalled estimator) runs with the model
acceleration on the node's own ``StateFallback`` (``state_missing``): a copy of the estimator's
filter (``estimator_config``) fed with `/imu` and the joints, anchored to every estimate that came,
so the legs keep stepping on a fresh attitude, velocity and height. An estimate whose attitude is
flagged stale (no IMU sample for the estimator's ``imu_timeout_s``: nothing replaces the attitude)
stops the walk: the stand pose on four feet, latched until re-armed, logged as an error.

Until armed (parameter ``armed``, service `/locomotion/arm`, std_srvs/SetBool) it holds the
joints at the stand pose; the launcher arms it once the graph passes its health check.

The walking layer's parameters come from ``config`` (default the package's `config/locomotion.yaml`)
and ``overrides`` (a YAML mapping over it, e.g. ``{swing: {kp: 25.0}}``), as the teacher's and the
bridge's do; a bad value stops the node with one line naming the key.
"""
from __future__ import annotations

import time
from typing import Any

from rtl_common.dds import confine

confine()

import numpy as np  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from geometry_msgs.msg import AccelStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402

from rtl_common.config import ConfigError, overrides_parameter  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import (accel_stamped, accel_to_array, attitude_stale, odom_arrays,  # noqa: E402
                                    seconds_of, stamp_of)
from rtl_common.sync import TickGate  # noqa: E402
from rtl_common.throttle import WarningThrottle  # noqa: E402
from rtl_common.tracking import DefaultReference  # noqa: E402
from rtl_interfaces.msg import FootContacts, JointCommands  # noqa: E402
from rtl_locomotion.joint_hold import hold_targets, load_joint_hold_config  # noqa: E402
from rtl_locomotion.leg_controller import LegController  # noqa: E402
from rtl_locomotion.locomotion_config import load_locomotion_config  # noqa: E402
from rtl_locomotion.state import RobotState, quat_to_rpy  # noqa: E402
from rtl_locomotion.state_fallback import StateFallback  # noqa: E402
from rtl_sensing.estimator import load_estimator_config  # noqa: E402
from rtl_sim_bridge.go2_model import JOINT_NAMES, load_robot_config  # noqa: E402

QOS = graph_qos()


def state_from_odom(msg: Odometry) -> RobotState:
    """RobotState from an Odometry (twist in the base frame); the height is the pose's z."""
    pos, quat, v_world, w_body = odom_arrays(msg)
    return RobotState(stamp=seconds_of(msg.header.stamp), position=pos, height=float(pos[2]), quat_wxyz=quat,
                      rpy=quat_to_rpy(quat), v_world=v_world, w_body=w_body)


class LegControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("leg_controller")
        path = self.declare_parameter("config", "").value
        overrides = overrides_parameter(str(self.declare_parameter("overrides", "").value), "{swing: {kp: 25.0}}")
        self.cfg = load_locomotion_config(path or None, overrides or None)
        self.state_topic = self.declare_parameter("state_topic", "/state/odom").value
        self.action_source = self.declare_parameter("action_source", "model").value
        if self.action_source not in ("model", "topic"):
            raise ConfigError("parameter 'action_source'", "<value>", "must be 'model' or 'topic'")
        self.default_ref = DefaultReference(float(self.declare_parameter("default_vx", 0.4).value),
                                            float(self.declare_parameter("default_wz", 0.0).value),
                                            float(self.declare_parameter("default_vx_ramp_s", 1.0).value))
        # Wall seconds to wait for the tick's action/reference before going on without them: short
        # in realtime (the motors must get a command every tick), long in lockstep (determinism).
        lockstep = self.declare_parameter("mode", "realtime").value == "lockstep"
        self.action_wait_s = float(self.declare_parameter("action_wait_s", 1.0 if lockstep else 0.1).value)
        # ... and for the tick's state estimate: without one the legs keep stepping on the last estimate
        # with zero desired acceleration; in lockstep this must come before the bridge gives up waiting
        # for a command (lockstep_timeout_s, 1 s), else the motors would hold their last targets
        self.state_wait_s = float(self.declare_parameter("state_wait_s", 0.4 if lockstep else 0.03).value)
        robot = load_robot_config()
        self.controller = LegController(self.cfg, robot)
        # the estimator's configuration (as the sensing node's estimator_config) for the fallback state
        est_path = self.declare_parameter("estimator_config", "").value
        self.fallback = StateFallback(load_estimator_config(est_path or None), robot=robot)
        self.armed = bool(self.declare_parameter("armed", True).value)
        self.stand = hold_targets(load_joint_hold_config(), robot)
        self.wait_for_reference = bool(self.declare_parameter("wait_for_reference", True).value)
        self.awaited = ["state"] + (["action"] if self.action_source == "topic" else []) + \
            (["reference"] if self.wait_for_reference else [])
        self.gate = TickGate(["joints", "contacts"] + self.awaited,
                             optional=[] if self.wait_for_reference else ["reference"])
        self.core = TickGate(["joints", "contacts"])
        self.state_missing = 0
        self.stopped_at: float | None = None     # sim time the attitude went stale (latched until re-armed)
        self._pending_since: float | None = None
        self._warn = WarningThrottle(self.get_logger().warning)   # once a second per kind
        self.expired_waits = 0          # ticks made without an awaited input after the wait ran out
        self.ticks = 0
        self.fallbacks = 0

        self.pub_cmd = self.create_publisher(JointCommands, "/joint_commands", QOS)
        self.pub_achieved = self.create_publisher(AccelStamped, "/locomotion/achieved_action", QOS)
        self.pub_model = self.create_publisher(AccelStamped, "/locomotion/model_action", QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/locomotion/leg_controller/diagnostics", QOS)
        self.create_subscription(JointState, "/joint_states", self._on("joints"), QOS)
        self.create_subscription(FootContacts, "/foot_contacts", self._on("contacts"), QOS)
        self.create_subscription(Odometry, self.state_topic, self._on("state"), QOS)
        self.create_subscription(TwistStamped, "/nav/reference", self._on("reference"), QOS)
        self.create_subscription(Imu, "/imu", self.on_imu, QOS)
        self.create_service(SetBool, "/locomotion/arm", self.on_arm)
        if self.action_source == "topic":
            self.create_subscription(AccelStamped, "/locomotion/action", self._on("action"), QOS)
        self.create_timer(0.01, self._on_wait_timer)
        privileged = " (PRIVILEGED ground truth: tests only)" if "ground_truth" in self.state_topic else ""
        self.get_logger().info(f"state from {self.state_topic}{privileged}, action from {self.action_source}, "
                               f"{self.cfg.stance.solver} stance forces")

    def on_arm(self, req: SetBool.Request, res: SetBool.Response) -> SetBool.Response:
        """Arm (walk) or disarm (joint hold at the stand pose)."""
        if req.data and (not self.armed or self.stopped_at is not None):   # also lifts a stop
            self.controller.reset()
            self.fallback.reset()
            self.stopped_at = None
        self.armed = bool(req.data)
        self.get_logger().info("armed: walking" if self.armed else "disarmed: joint hold at the stand pose")
        res.success, res.message = True, "armed" if self.armed else "disarmed"
        return res

    def on_imu(self, msg: Imu) -> None:
        o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        self.fallback.imu(seconds_of(msg.header.stamp), (o.w, o.x, o.y, o.z), (g.x, g.y, g.z), (a.x, a.y, a.z))

    def _on(self, name: str):
        def callback(msg: Any) -> None:
            stamp = seconds_of(msg.header.stamp)
            self.gate.put(name, stamp, msg)
            if name in self.core.required:
                self.core.put(name, stamp, msg)
            self._try_tick()
        return callback

    def _try_tick(self, force: bool = False) -> None:
        """Tick when every input of the tick is in; after ``action_wait_s`` without the awaited ones
        (action, reference) tick anyway: a missing action means the model acceleration."""
        t = self.gate.ready()
        if t is not None:
            self._pending_since = None
            self.core.take(t)
            self.tick(t, self.gate.take(t))
            return
        t = self.core.ready()
        if t is None:
            return
        if not force:
            self._pending_since = self._pending_since or time.monotonic()
            return
        self._pending_since = None
        late = [n for n in self.awaited if not self._input_in(n, t)]
        self.expired_waits += 1
        self._warn(f"t={t:.2f}: no {', '.join(late)} for this tick within the wait; going on without "
                   f"({self.expired_waits} such ticks so far)", "wait")
        self.core.take(t)
        self.gate.last_tick = t
        inputs = {n: self.gate.latest(n)[1] for n in self.core.required}
        for name in ("reference", "action", "state"):
            entry = self.gate.latest(name)
            fresh = entry is not None and (name == "reference" or abs(entry[0] - t) < 1e-4)
            inputs[name] = entry[1] if fresh else None
        if inputs["state"] is None:
            entry = self.gate.latest("state")
            inputs["state"] = entry[1] if entry is not None else None
            inputs["state_missing"] = True
        self.tick(t, inputs)

    def _state_in(self, t: float) -> bool:
        return self._input_in("state", t)

    def _input_in(self, name: str, t: float) -> bool:
        entry = self.gate.latest(name)
        return entry is not None and abs(entry[0] - t) < 1e-4

    def _on_wait_timer(self) -> None:
        if self._pending_since is None:
            return
        t = self.core.ready()
        wait = self.action_wait_s if t is None or self._state_in(t) else min(self.state_wait_s, self.action_wait_s)
        if time.monotonic() - self._pending_since > wait:
            self._try_tick(force=True)

    def tick_standing(self, t: float) -> None:
        """Joint hold at the stand pose for tick ``t``."""
        h = self.stand
        cmd = JointCommands(name=list(h.names), q=h.q.tolist(), dq=h.dq.tolist(), kp=h.kp.tolist(),
                            kd=h.kd.tolist(), tau_ff=h.tau_ff.tolist())
        cmd.header.stamp = stamp_of(t)
        self.pub_cmd.publish(cmd)

    def tick(self, t: float, inputs: dict[str, Any]) -> None:
        if not self.armed:
            self.tick_standing(t)
            return
        joints: JointState = inputs["joints"]
        contacts: FootContacts = inputs["contacts"]
        if inputs["state"] is None:               # armed before any estimate: hold the stand pose
            self.tick_standing(t)
            return
        if self.stopped_at is None and not inputs.get("state_missing") and attitude_stale(inputs["state"]):
            self.stopped_at = t
            self.get_logger().error(f"IMU lost at t={t:.2f}: the estimate's attitude is stale; stopped on four feet "
                                    "(stand pose) until re-armed")
        if self.stopped_at is not None:           # latched until re-armed
            self.tick_standing(t)
            return
        stale = bool(inputs.get("state_missing"))
        self.state_missing = self.state_missing + 1 if stale else 0
        ref = inputs.get("reference")
        vx, wz = (ref.twist.linear.x, ref.twist.angular.z) if ref is not None else self.default_ref.at(t)
        index = {name: i for i, name in enumerate(joints.name)}
        order = [index[n] for n in JOINT_NAMES]
        q = np.asarray(joints.position)[order]
        dq = np.asarray(joints.velocity)[order]
        in_contact = np.asarray(contacts.in_contact, bool)
        self.fallback.joints(t, q, dq, in_contact)
        state = state_from_odom(inputs["state"])
        if stale:                            # no estimate for this tick: the fallback state (the last
            state = self.fallback.state(t) or state   # estimate only before any anchor)
        else:
            self.fallback.anchor(state)
        model = self.controller.model_action(state, vx, wz)
        if stale:
            action: Any = model             # the teacher and the coordinator are blind too
        elif self.action_source == "topic":
            msg = inputs.get("action")
            action = accel_to_array(msg.accel) if msg is not None else None
        else:
            action = model
        targets, diag = self.controller.step(t, state, q, dq, in_contact, action, vx, wz)
        reason = diag["action_rejected"] or ("missing" if action is None else "")
        if stale:
            reason = "state_missing"
            source = "the fallback state (IMU, legs)" if self.fallback.gap_ticks else "the last estimate"
            self._warn(f"no state estimate for t={t:.2f} ({self.state_missing} ticks): model acceleration "
                       f"on {source}", "action", now_too=self.state_missing == 1)
        if diag["action_used"] == "model" and self.action_source == "topic":
            self.fallbacks += 1
            self._warn(f"action {reason or 'invalid'} at t={t:.2f}: model acceleration used "
                       f"({self.fallbacks} ticks so far)", "action")
        cmd = JointCommands(name=list(targets.names), q=targets.q.tolist(), dq=targets.dq.tolist(),
                            kp=targets.kp.tolist(), kd=targets.kd.tolist(), tau_ff=targets.tau_ff.tolist())
        cmd.header.stamp = stamp_of(t)
        self.pub_cmd.publish(cmd)
        self.pub_achieved.publish(accel_stamped(diag["a_achieved"], t))
        self.pub_model.publish(accel_stamped(model, t))
        self.ticks += 1
        status = DiagnosticStatus(name="leg_controller", hardware_id="go2",
                                  level=DiagnosticStatus.OK if diag["qp_status"] == "solved" else DiagnosticStatus.WARN,
                                  message=f"qp {diag['qp_status']}, action {diag['action_used']}")
        status.values = [KeyValue(key="qp_status", value=str(diag["qp_status"])),
                         KeyValue(key="qp_solve_time_ms", value=f"{1e3 * diag['solve_time_s']:.3f}"),
                         KeyValue(key="action_used", value=diag["action_used"]),
                         KeyValue(key="action_rejected", value=reason),
                         KeyValue(key="a_desired", value=" ".join(f"{v:.3f}" for v in diag["a_desired"])),
                         KeyValue(key="a_achieved", value=" ".join(f"{v:.3f}" for v in diag["a_achieved"])),
                         KeyValue(key="stance", value="".join("1" if s else "0" for s in diag["stance_mask"])),
                         KeyValue(key="fallback_ticks", value=str(self.fallbacks))]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = cmd.header.stamp
        self.pub_diag.publish(arr)


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(LegControllerNode, args)
    except ConfigError as err:
        print(f"leg_controller: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
