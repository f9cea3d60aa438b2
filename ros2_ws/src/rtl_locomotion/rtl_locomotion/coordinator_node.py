"""Coordinator node: arbitrates between the HP-Student and the HA-Teacher every control tick.

Gathers by stamp `/state/error` and `/locomotion/teacher/patch` (required), and the student's
`/locomotion/student/action` (waited for up to ``student_wait_s`` of wall time — 0.05 s in realtime,
1 s in lockstep, parameter ``mode`` — while the student is live, i.e. answered one of the last two
ticks, or has not answered yet and the run is in its first two ticks; then decided without it, and
at once when the next tick's error or patch comes first: every tick gets its decision. Missing, stale,
non-finite or out-of-set student actions are replaced by the teacher's). Publishes `/locomotion/action`
(AccelStamped, the applied action) and
`/locomotion/status` (rtl_interfaces/CoordinatorStatus: mode, reason, e, e'Pe, both candidates,
patch age, certificate flag, counters). The state machine is :class:`Coordinator` (no ROS).

With ``transitions`` (default true) it also publishes the learning transitions
`/locomotion/transitions` (rtl_interfaces/Transition: ``(o, a, r, o', done, source)``, stamped with the
tick of ``o``; the teacher's ticks as the paper's eq. 21), one per pair of consecutive decisions. They
are built by :class:`rtl_locomotion.student.transitions.TransitionBuilder` (the code `rtl learn` uses on
bags) from its decisions, the latest `/state/odom` pose, `/nav/status` waypoint and `/joint_states`
power, with the reward of the student configuration ``student_config`` (a path or profile name; empty:
student.yaml). The learning student ingests them.

With ``log_dir`` set, the coordinator also writes its own arbitration stream to an MCAP bag
there (rosbag2 layout, :mod:`rtl_common.mcap_writer`): every input it decided on (the error,
the teacher's patch, the student's action) and every decision (status and applied action), so
the safety layer's record never depends on another process.
"""
from __future__ import annotations

import time
from typing import Any

from rtl_common.dds import confine

confine()

import numpy as np  # noqa: E402
from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import accel_to_array, array_to_accel, seconds_of, stamp_of  # noqa: E402
from rtl_common.sync import STAMP_TOLERANCE_S, TickGate  # noqa: E402
from rtl_interfaces.msg import CoordinatorStatus, NavStatus, TeacherPatch, TrackingError, Transition  # noqa: E402
from rtl_locomotion.coordinator import MODE_TEACHER, Coordinator, load_coordinator_config  # noqa: E402
from rtl_locomotion.teacher_model import TeacherAction, load_teacher_config  # noqa: E402
from rtl_locomotion.teacher_node import tick_of  # noqa: E402

QOS = graph_qos()


def teacher_action_of(msg: TeacherPatch, tick: int) -> TeacherAction:
    return TeacherAction(action=accel_to_array(msg.action), certified=msg.certified, patch_active=msg.patch_active,
                         patch_start=None if msg.patch_start < 0 else int(msg.patch_start),
                         age_ticks=int(msg.age_ticks), level=msg.level, e_star=np.asarray(msg.e_star, float),
                         tick=tick, reason=msg.reason)


class CoordinatorNode(Node):
    def __init__(self) -> None:
        super().__init__("coordinator")
        cfg_path = self.declare_parameter("config", "").value
        teacher_profile = self.declare_parameter("teacher_config", "").value
        self.period = float(self.declare_parameter("control_period", 0.02).value)
        # Wall seconds to wait for a live student's action of this tick: short in realtime (the robot
        # cannot wait), long in lockstep (the run must not depend on the machine's load). A student
        # silent for more than two ticks is not waited for at all: it is missing and the teacher acts.
        lockstep = self.declare_parameter("mode", "realtime").value == "lockstep"
        self.student_wait_s = float(self.declare_parameter("student_wait_s", 1.0 if lockstep else 0.05).value)
        self.coordinator = Coordinator(load_coordinator_config(cfg_path or None),
                                       load_teacher_config(teacher_profile or None))
        self.gate = TickGate(["error", "teacher"], optional=["student"])
        self._pending: tuple[float, float] | None = None  # (tick time, wall time it became ready)
        self._first_t: float | None = None  # the first tick this node decided on (sim s)
        self._last_mode = ""
        self.pub_action = self.create_publisher(AccelStamped, "/locomotion/action", QOS)
        self.pub_status = self.create_publisher(CoordinatorStatus, "/locomotion/status", QOS)
        self.create_subscription(TrackingError, "/state/error", self._on("error"), QOS)
        self.create_subscription(TeacherPatch, "/locomotion/teacher/patch", self._on("teacher"), QOS)
        self.create_subscription(AccelStamped, "/locomotion/student/action", self._on("student"), QOS)
        self.create_timer(0.005, self._on_wait_timer)
        self.builder = None
        self._prev_t: float | None = None
        if bool(self.declare_parameter("transitions", True).value):
            from rtl_locomotion.student.config import config_path, load_student_config
            from rtl_locomotion.student.reward import Reward
            from rtl_locomotion.student.transitions import TransitionBuilder

            scfg = load_student_config(config_path(str(self.declare_parameter("student_config", "").value)))
            self.builder = TransitionBuilder(Reward(scfg.reward))
            self.pub_transition = self.create_publisher(Transition, "/locomotion/transitions", QOS)
            for topic, kind in (("/state/odom", Odometry), ("/nav/status", NavStatus), ("/joint_states", JointState)):
                self.create_subscription(kind, topic, lambda msg, topic=topic: self.builder.feed(topic, msg), QOS)
        log_dir = self.declare_parameter("log_dir", "").value
        self.log = None
        if log_dir:
            from rtl_common.mcap_writer import BagWriter

            self.log = BagWriter(log_dir)
            self.create_timer(0.5, self.log.flush_if_due)
            self.get_logger().info(f"arbitration log: {self.log.path}")

    def _on(self, name: str):
        def callback(msg: Any) -> None:
            stamp = seconds_of(msg.header.stamp)
            if self._pending is not None and name in self.gate.required and stamp > self._pending[0] + STAMP_TOLERANCE_S:
                # the next tick has begun while this one waits for the student: decide this one now, without
                # it (held or missing), rather than lose it and report the next one as a state gap
                self._try_decide(force=True)
            self.gate.put(name, stamp, msg)
            self._try_decide()
        return callback

    def _try_decide(self, force: bool = False) -> None:
        t = self.gate.ready()
        if t is None:
            self._pending = None
            return
        student = self.gate.latest("student")
        if self._first_t is None:
            self._first_t = t
        # live: answered one of the last two ticks; before any answer, the first two ticks count
        # as live too (a student that is up gets its first tick, one that is not costs two waits)
        last = student[0] if student is not None else self._first_t - self.period
        live = last >= t - 2.0 * self.period - STAMP_TOLERANCE_S
        if not force and live and last < t - STAMP_TOLERANCE_S:
            if self._pending is None or abs(self._pending[0] - t) > STAMP_TOLERANCE_S:
                self._pending = (t, time.monotonic())
            return  # wait a little for the student's action for this very tick
        self._pending = None
        self.decide(t, self.gate.take(t))

    def _on_wait_timer(self) -> None:
        if self._pending is not None and time.monotonic() - self._pending[1] > self.student_wait_s:
            self._try_decide(force=True)

    def decide(self, t: float, inputs: dict[str, Any]) -> None:
        err: TrackingError = inputs["error"]
        tick = tick_of(t, self.period)
        teacher = teacher_action_of(inputs["teacher"], tick)
        student_msg = inputs.get("student")
        student, stamp = (None, None) if student_msg is None else (
            accel_to_array(student_msg.accel), seconds_of(student_msg.header.stamp))
        d = self.coordinator.step(tick, t, np.asarray(err.e, float), np.asarray(err.s, float), student, stamp,
                                  teacher)
        out = AccelStamped(accel=array_to_accel(d.applied))
        out.header.stamp = stamp_of(t)
        out.header.frame_id = "base_link"
        self.pub_action.publish(out)
        c = d.counters
        status = CoordinatorStatus(
            mode=d.mode if d.source != "standstill" else "stand", reason=d.reason,
            e=[float(v) if np.isfinite(v) else 0.0 for v in d.e], etpe=float(d.ePe) if np.isfinite(d.ePe) else -1.0,
            student_action=array_to_accel(np.nan_to_num(d.student_action) if d.student_action is not None
                                          else np.zeros(6)),
            teacher_action=array_to_accel(d.teacher_action if d.teacher_action is not None else np.zeros(6)),
            applied_action=out.accel, patch_age_ticks=max(0, int(d.patch_age or 0)), certified=d.certified,
            teacher_steps_left=max(0, int(d.window_end - tick)) if d.mode == MODE_TEACHER and d.window_end else 0,
            tick=tick, teacher_activations=int(c.get("patches", 0)),
            uncertified_ticks=int(c.get("uncertified_ticks", 0)),
            rejected_student_actions=int(sum(c.get(k, 0) for k in ("student_missing", "student_stale",
                                                                   "student_nonfinite", "student_outside_A"))))
        status.header.stamp = out.header.stamp
        self.pub_status.publish(status)
        transition = self.transition(t, status)
        if self.log is not None:
            t_ns = int(round(t * 1e9))
            self.log.write_message("/state/error", err, t_ns)
            self.log.write_message("/locomotion/teacher/patch", inputs["teacher"], t_ns)
            if student_msg is not None:
                self.log.write_message("/locomotion/student/action", student_msg, t_ns)
            self.log.write_message("/locomotion/status", status, t_ns)
            self.log.write_message("/locomotion/action", out, t_ns)
            if transition is not None:
                self.log.write_message("/locomotion/transitions", transition, t_ns)
        if d.mode != self._last_mode:
            self.get_logger().info(f"t={t:.2f} {d.mode} in charge ({d.reason}), teacher gain {d.teacher_level}, "
                                   f"{'certified' if d.certified else 'uncertified'}")
            self._last_mode = d.mode

    def transition(self, t: float, status: CoordinatorStatus) -> Transition | None:
        """Publish the transition this decision completes (from the previous tick to this one), if any."""
        if self.builder is None:
            return None
        prev_t, self._prev_t = self._prev_t, t
        row = self.builder.feed("/locomotion/status", status)
        if row is None or prev_t is None:
            return None
        o, a, r, o2, done, src = row
        msg = Transition(obs=[float(v) for v in o], action=[float(v) for v in a], reward=float(r),
                         next_obs=[float(v) for v in o2], done=bool(done), source=int(src))
        msg.header.stamp = stamp_of(prev_t)
        msg.header.frame_id = "base_link"
        self.pub_transition.publish(msg)
        return msg

    def close(self) -> None:
        if self.log is not None:
            self.log.close()


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(CoordinatorNode, args)
    except ConfigError as err:
        print(f"coordinator: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
