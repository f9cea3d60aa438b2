"""HP-Student node: answers every `/state/error` with `/locomotion/student/action`, stamped like it.

Observation ``o = [d_wp, psi_wp, e]`` (rtl_locomotion.student.normalization): ``e`` from the error
message, the pose from the latest `/state/odom`, the current waypoint from the latest `/nav/status`
(before the first status: d_wp = psi_wp = 0). The action comes from a numpy snapshot of the actor
(``ActingPolicy``: no torch on the control path, no lock shared with learning).

Parameters: ``checkpoint`` (path; empty: the shipped ``rtl_bringup/models/student.pt`` when present,
else an untrained actor, which asks for ~0 acceleration), ``config`` (student YAML), ``explore``
(Gaussian exploration; default: on while learning), ``learn`` (default false: frozen, for evaluation),
``log_dir`` (launcher-given run directory: ``save_to`` defaults to ``log_dir/student.pt``),
``save_to`` (checkpoint written atomically every ``save_every_s`` wall seconds and at shutdown while
learning; default: none). A checkpoint whose normalisation differs from the configuration is refused
(exit 2): a policy must run in the units it learned in. ``config`` may name a profile: ``runtime``
is ``config/student_runtime.yaml`` (critic warm-up, small actor step, actions within a trust region of the
physics prior: learning from the shipped prior).

Learning: the node ingests the coordinator's learning transitions `/locomotion/transitions`
(rtl_interfaces/Transition ``(o, a, r, o', done, source)``: the applied action and who chose it, so the
teacher's ticks go in as the paper's eq. 21) into its replay buffer, and a :class:`BackgroundLearner`
thread updates the networks at ``update_ratio`` per transition; acting uses the learner's acting copy and
never waits for an update. (The coordinator computes the reward with its ``student_config``: give both
nodes the same one, as the runtime launch profile does.)
"""
from __future__ import annotations

from pathlib import Path

from rtl_common.dds import confine

confine()

import numpy as np  # noqa: E402
from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402

from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import array_to_accel  # noqa: E402
from rtl_interfaces.msg import NavStatus, TrackingError, Transition  # noqa: E402
from rtl_locomotion.student.checkpoint import CheckpointError, load_checkpoint  # noqa: E402
from rtl_locomotion.student.config import ACTION_DIM, OBS_DIM, config_path, load_student_config  # noqa: E402
from rtl_locomotion.student.normalization import Normalization, waypoint_observation  # noqa: E402

QOS = graph_qos()


def shipped_checkpoint() -> Path | None:
    """The checkpoint shipped with the repository (built by `rtl train`, see README), if installed."""
    try:
        from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT
    except ImportError:
        return None
    return DEFAULT_CHECKPOINT if DEFAULT_CHECKPOINT.is_file() else None


class StudentNode(Node):
    def __init__(self) -> None:
        super().__init__("student")
        import torch

        from rtl_locomotion.student.agent import Agent

        self.cfg = load_student_config(config_path(self.declare_parameter("config", "").value))
        torch.set_num_threads(int(self.cfg.agent.torch_threads))
        self.norm = Normalization.from_config(self.cfg)
        agent = Agent(self.cfg.agent)
        ckpt = self.declare_parameter("checkpoint", "").value or shipped_checkpoint()
        self.checkpoint = str(ckpt or "")
        if ckpt:
            try:
                load_checkpoint(ckpt, agent, self.norm)
            except (CheckpointError, OSError) as err:
                raise ConfigError(f"parameter 'checkpoint' ({ckpt})", "<file>", str(err)) from None
        if agent.needs_prior:
            from rtl_locomotion.student.prior import prior_matrix
            agent.set_prior(prior_matrix(self.norm))
        from rtl_locomotion.student.learner import BackgroundLearner
        from rtl_locomotion.student.replay_buffer import ReplayBuffer
        from rtl_locomotion.student.reward import Reward
        from rtl_locomotion.student.transitions import TransitionBuilder  # here: the latest pose and waypoint

        self.learn = bool(self.declare_parameter("learn", False).value)
        self.explore = bool(self.declare_parameter("explore", self.learn).value)
        log_dir = str(self.declare_parameter("log_dir", "").value)
        self.save_to = str(self.declare_parameter("save_to", str(Path(log_dir) / "student.pt") if log_dir else "").value)
        self.buffer = ReplayBuffer(self.cfg.buffer.capacity)
        self.learner = BackgroundLearner(agent, self.buffer, self.cfg.learner)
        self.learner.freeze(not self.learn)
        self.builder = TransitionBuilder(Reward(self.cfg.reward))
        self.transitions = 0
        self.rejected = 0                # transitions of the wrong shape or not finite
        if self.learn:
            self.learner.start()
            self.create_subscription(Transition, "/locomotion/transitions", self.on_transition, QOS)
            if self.save_to:
                self.create_timer(float(self.declare_parameter("save_every_s", 30.0).value), self.save)
        self.pub = self.create_publisher(AccelStamped, "/locomotion/student/action", QOS)
        self.create_subscription(TrackingError, "/state/error", self.on_error, QOS)
        self.create_subscription(Odometry, "/state/odom", self.on_odom, QOS)
        self.create_subscription(NavStatus, "/nav/status", self.on_status, QOS)
        self.get_logger().info(f"student from {self.checkpoint or 'an untrained actor'}"
                               f"{', exploring' if self.explore else ''}")

    def on_odom(self, msg: Odometry) -> None:
        self.builder.feed("/state/odom", msg)      # the builder holds the pose the observation uses

    def on_status(self, msg: NavStatus) -> None:
        self.builder.feed("/nav/status", msg)      # ... and the current waypoint

    def on_transition(self, msg: Transition) -> None:
        """One of the coordinator's transitions: into the buffer (normalised), then learn."""
        o, a, o2 = (np.asarray(v, dtype=float) for v in (msg.obs, msg.action, msg.next_obs))
        if o.shape != o2.shape or o.shape != (OBS_DIM,) or a.shape != (ACTION_DIM,) or not (
                np.all(np.isfinite(o)) and np.all(np.isfinite(o2)) and np.all(np.isfinite(a))
                and np.isfinite(msg.reward)):
            self.rejected += 1
            return
        n = self.norm
        self.buffer.add(n.obs.normalize(o), n.action.to_unit(a), float(msg.reward), n.obs.normalize(o2),
                        bool(msg.done), int(msg.source))
        self.transitions += 1
        self.learner.notify_steps(1)

    def save(self) -> None:
        if not self.save_to:
            return
        from rtl_common.config import to_dict
        from rtl_locomotion.student.checkpoint import save_checkpoint

        with self.learner.paused() as agent:
            save_checkpoint(self.save_to, agent, self.norm, to_dict(self.cfg),
                            counts={"env_steps": self.transitions}, extra={"learned_on": "robot"})

    def close(self) -> None:
        if self.learn:
            self.learner.stop()
            self.save()
            st = self.learner.stats()
            print(f"student: learned {st['updates']} updates on {self.transitions} transitions"   # rosout is gone
                  + (f"; checkpoint {self.save_to}" if self.save_to else ""), flush=True)

    def observation(self, e: np.ndarray) -> np.ndarray:
        return waypoint_observation(self.builder.pose, self.builder.goal, e)

    def on_error(self, msg: TrackingError) -> None:
        e = np.asarray(msg.e, dtype=float)
        if e.shape != (10,) or not np.all(np.isfinite(e)):
            return                       # nothing sensible to say: the coordinator replaces a missing action
        u = self.learner.act(self.norm.obs.normalize(self.observation(e)), explore=self.explore)
        a = self.norm.action.to_physical(u)
        out = AccelStamped(accel=array_to_accel(a))
        out.header.stamp = msg.header.stamp
        out.header.frame_id = "base_link"
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(StudentNode, args)
    except ConfigError as err:
        print(f"student: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
