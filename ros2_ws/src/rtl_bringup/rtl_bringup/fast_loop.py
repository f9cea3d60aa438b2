"""The whole graph in one process, without ROS: the fast loop for training and evaluation.

The same core objects the nodes wrap, wired in the order the lockstep ROS graph runs them, so the
two cannot drift apart (``tests/bringup/test_fast_loop_equivalence.py`` checks it):

per physics step: motor torques and integration (``Simulator.step``); the IMU sample when due
(``imu_hz``) -> ``StateEstimator.predict``. Per control tick ``k`` (time ``t``):

1. joint states + foot contacts -> ``StateEstimator.correct`` -> estimate ``s(k)``; the tracking
   error ``e(k) = s(k) - s_d`` with the reference of the previous tick (as the sensing node has it);
2. on a camera tick, the depth cloud -> ``CloudProcessor`` (world frame) -> ``Navigator.add_cloud``;
3. every ``1 / replan_hz`` s the navigator re-plans from the estimated pose -> reference (vx, wz);
4. the HA-Teacher (``Teacher.step``) and the student (observation ``[d_wp, psi_wp, e]``) propose;
   the ``Coordinator`` decides; the student learns from the transition it records;
5. the ``LegController`` turns the applied action into joint targets -> ``Simulator.submit_command``.

``state_stalls`` emulates a stalled estimator (the graph's fault tests drop its messages): on those
ticks the teacher, the coordinator and the student get nothing (they read the estimator's tracking
error), and the leg controller acts with the model acceleration on its own ``StateFallback``, as
the leg controller node does. ``imu_outages`` drops IMU samples: once the estimate's attitude is
stale (the estimator's ``imu_timeout_s``) the legs hold the stand pose for the rest of the episode, as
the leg controller node does until re-armed, and nothing upstream is asked any more.

Privileged ground truth is read only for the episode's metrics (fall, collision, energy) and, when
``state_source = ground_truth`` (tests), as the state.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Protocol

import numpy as np

from rtl_common.sync import wire_time, wire_velocity
from rtl_common.tracking import DefaultReference, desired_state, tracking_error
from rtl_locomotion.coordinator import Coordinator, Decision, load_coordinator_config
from rtl_locomotion.joint_hold import hold_targets, load_joint_hold_config
from rtl_locomotion.leg_controller import LegController
from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.state import RobotState, quat_to_rpy
from rtl_locomotion.state_fallback import StateFallback
from rtl_locomotion.student.normalization import waypoint_observation
from rtl_locomotion.student.reward import motor_power_samples
from rtl_locomotion.teacher import Teacher
from rtl_locomotion.teacher_model import load_teacher_config
from rtl_navigation.nav_config import load_navigation_config
from rtl_navigation.navigator import Navigator
from rtl_sensing.cloud import CloudProcessor, load_cloud_config
from rtl_sensing.estimator import StateEstimator, load_estimator_config
from rtl_sim_bridge.sim_config import load_sim_config
from rtl_sim_bridge.simulator import Simulator
from rtl_sim_bridge.world import load_world_config

STATE_SOURCES = ("estimator", "ground_truth")


def _inside(t: float, windows: tuple[tuple[float, float], ...]) -> bool:
    """True when ``t`` (s) lies in one of the ``(start, duration)`` windows."""
    return any(t0 - 1e-9 <= t < t0 + dur - 1e-9 for t0, dur in windows)


class Student(Protocol):
    """What the loop asks of a student (the learning agent, a scripted one, or none)."""

    def act(self, tick: int, t: float, obs: np.ndarray) -> np.ndarray | None:
        """The proposed action (6,) for this tick, or None when it sends nothing."""


@dataclass
class LoopOptions:
    """How one fast loop is wired. Defaults = the default launch profile's graph."""

    world: str = "wild"
    seed: int = 0
    state_source: str = "estimator"     # estimator | ground_truth (privileged; tests)
    navigation: bool = True             # plan on the camera cloud; False: constant (vx_ref, wz_ref)
    vx_ref: float = 0.4                 # m/s, the reference without navigation (and before the first plan)
    wz_ref: float = 0.0                 # rad/s
    vx_ramp_s: float = 1.0              # s, vx_ref ramps in from 0 over this sim time (the nodes' default_vx_ramp_s)
    teacher: bool = True                # False: no teacher and no coordinator (the student acts alone)
    teacher_profile: str | None = None  # teacher YAML profile name or path (None: default)
    teacher_overrides: dict | None = None
    worker_mode: str = "inline"         # the teacher's solve-ahead worker; inline is deterministic
    coordinator_config: str | None = None
    max_time_s: float = 120.0           # episode time limit, sim s
    stop_when_done: bool = True
    sim_overrides: dict | None = None
    locomotion_overrides: dict | None = None   # over locomotion.yaml (the walking layer), like the nodes' overrides
    state_stalls: tuple[tuple[float, float], ...] = ()   # (start s > 0, duration s): the estimator's output withheld
    imu_outages: tuple[tuple[float, float], ...] = ()    # (start s > 0, duration s): IMU samples lost


@dataclass
class TickRecord:
    """What happened at one control tick."""

    tick: int
    t: float
    s: np.ndarray
    e: np.ndarray
    obs: np.ndarray
    applied: np.ndarray
    source: str                 # student | teacher | standstill | model (no student and no teacher)
    reason: str
    certified: bool
    vx_ref: float
    wz_ref: float
    power_w: float              # mean motor power over the tick's physics steps
    decision: Decision | None = None


@dataclass
class LegTick:
    """The leg controller's last tick, for diagnostics: its joint targets and diagnostics, the joints it read."""

    targets: Any                 # JointTargets
    diag: dict[str, Any]         # LegController.step's diagnostics (stance mask, the QP's result, ...)
    q: np.ndarray                # (12,) measured joint angles, rad
    dq: np.ndarray               # (12,) rad/s


@dataclass
class Sensed:
    """The first half of a tick (:meth:`FastLoop.sense`): what the student's observation is made of."""

    tick: int
    t: float
    q: np.ndarray
    dq: np.ndarray
    contacts: Any
    state: RobotState
    e: np.ndarray
    obs: np.ndarray


@dataclass
class EpisodeResult:
    """One episode's outcome (Table I columns) and its per-tick record."""

    seed: int
    fell: bool = False
    fall_time: float | None = None
    collided: bool = False
    collisions: list[str] = field(default_factory=list)
    waypoints_reached: int = 0
    waypoints_total: int = 0
    done: bool = False
    sim_time: float = 0.0
    wall_time: float = 0.0
    energy_j: float = 0.0
    teacher_ticks: int = 0
    ticks: int = 0
    patches: int = 0
    certified_ticks: int = 0
    stop_reason: str = ""
    records: list[TickRecord] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.done and not self.fell

    @property
    def travel_time(self) -> float:
        return self.sim_time

    @property
    def avg_power_w(self) -> float:
        return self.energy_j / self.sim_time if self.sim_time > 0 else 0.0

    @property
    def teacher_share(self) -> float:
        return self.teacher_ticks / self.ticks if self.ticks else 0.0

    def summary(self) -> dict[str, Any]:
        return {"seed": self.seed, "success": self.success, "fell": self.fell, "collision": self.collided,
                "waypoints": f"{self.waypoints_reached}/{self.waypoints_total}",
                "travel_time_s": round(self.sim_time, 2), "avg_power_w": round(self.avg_power_w, 1),
                "energy_j": round(self.energy_j, 1), "teacher_share": round(self.teacher_share, 3),
                "patches": self.patches, "stop": self.stop_reason}


class FastLoop:
    """Simulator, estimator, navigator, leg controller, teacher, coordinator and a student in one process."""

    def __init__(self, opts: LoopOptions | None = None, student: Student | None = None) -> None:
        self.opts = opts or LoopOptions()
        if self.opts.state_source not in STATE_SOURCES:
            raise ValueError(f"state_source must be one of {STATE_SOURCES} (got {self.opts.state_source!r})")
        o = self.opts
        for name in ("state_stalls", "imu_outages"):
            for stall in getattr(o, name):
                if len(stall) != 2 or not (stall[0] > 0.0 and stall[1] > 0.0):
                    raise ValueError(f"{name}: each is (start_s > 0, duration_s > 0), got {stall!r}")
            if getattr(o, name) and o.state_source != "estimator":
                raise ValueError(f"{name} need state_source 'estimator' (they act on its inputs and output)")
        overrides = {"world": o.world, "seed": o.seed, "camera_enabled": o.navigation, **(o.sim_overrides or {})}
        self.sim = Simulator(load_sim_config(overrides=overrides))
        self.loc_cfg = load_locomotion_config(overrides=o.locomotion_overrides)
        self.ctrl = LegController(self.loc_cfg, self.sim.robot_cfg)
        self.estimator = StateEstimator(load_estimator_config(), robot=self.sim.robot_cfg)
        self.cloud = CloudProcessor(load_cloud_config())
        self.nav_cfg = load_navigation_config()
        self.nav_cfg.waypoints.waypoints = [list(w) for w in load_world_config(o.world).waypoints]
        self.teacher: Teacher | None = None
        self.coordinator: Coordinator | None = None
        if o.teacher:
            t_over = dict(o.teacher_overrides or {})
            t_over.setdefault("worker", {})["mode"] = o.worker_mode
            if o.worker_mode == "inline":   # reproducible: no decision depends on the wall clock
                t_over.setdefault("solver", {})["wall_clock_budgets"] = False
                # untimed, the trigger tick always solves for its own state: no solving ahead
                t_over["worker"].setdefault("ahead", False)
            tcfg = load_teacher_config(o.teacher_profile, overrides=t_over)
            self.teacher = Teacher(tcfg)
            self.coordinator = Coordinator(load_coordinator_config(o.coordinator_config), tcfg)
        self.student = student
        self.fallback = StateFallback(load_estimator_config(), robot=self.sim.robot_cfg) if o.state_stalls else None
        self._stand = hold_targets(load_joint_hold_config(), self.sim.robot_cfg)
        self.reset()

    # -- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Back to the start (a new world with a new ``seed``); all components restart."""
        self.sim.reset(seed)
        self.ctrl.reset()
        gt = self.sim.ground_truth()
        self.estimator.reset(position=gt.pos[:2], stamp=None)
        if self.fallback is not None:
            self.fallback.reset()
        self.navigator = Navigator(self.nav_cfg)
        if self.teacher is not None:
            self.teacher.reset()
        if self.coordinator is not None:
            self.coordinator.reset()
        self.tick = 0
        self.last_leg: LegTick | None = None       # the leg controller's last tick (diagnostics)
        self.stopped_at: float | None = None    # the attitude went stale: the stand pose from then on
        self._default_ref = DefaultReference(self.opts.vx_ref, self.opts.wz_ref, self.opts.vx_ramp_s)
        self._ref = self._default_ref.at(0.0)
        self._e_ref = self._ref              # the reference the sensing node has when it computes e
        self._last_plan = -math.inf
        self._goal: tuple[float, float] | None = None
        self._nav_done = False
        self._n_imu = max(1, int(round(1.0 / (self.sim.cfg.rates.imu_hz * self.sim.dt))))
        self._qd_steps = np.zeros((self.sim.steps_per_tick, len(self.sim.limits.names)))
        self._tau_steps = np.zeros_like(self._qd_steps)
        self._camera_every = (max(1, int(round(1.0 / (self.sim.cfg.camera.rate_hz * self.sim.dt))))
                              if self.opts.navigation else 0)

    def close(self) -> None:
        if self.teacher is not None:
            self.teacher.close()

    # -- one tick --------------------------------------------------------------------------
    def _state(self) -> RobotState:
        if self.opts.state_source == "ground_truth":
            return RobotState.from_ground_truth(self.sim.ground_truth())
        est = self.estimator.estimate()
        return RobotState(stamp=self.sim.time, position=np.asarray(est.position, float).copy(),
                          height=float(est.position[2]), quat_wxyz=np.asarray(est.quat_wxyz, float).copy(),
                          rpy=quat_to_rpy(est.quat_wxyz), v_world=np.asarray(est.v_world, float).copy(),
                          w_body=np.asarray(est.w_body, float).copy())

    def _navigate(self, t: float, state: RobotState) -> None:
        if not self.opts.navigation:
            return
        if self.sim.physics_steps % self._camera_every == 0:
            est = self.estimator.estimate()
            res = self.cloud.process(self.sim.camera_points(), t, est.stamp, est.position, est.quat_wxyz)
            if res.ok:
                self.navigator.add_cloud(res.points, t, t)
        period = 1.0 / self.nav_cfg.planner.replan_hz
        if t < self._last_plan + period - 1e-6:
            return
        self._last_plan = t
        step = self.navigator.step(t, (float(state.position[0]), float(state.position[1]), state.yaw))
        self._ref = (float(step.plan.vx), float(step.plan.wz))
        prog = step.progress
        self._goal = None if prog.goal is None else (float(prog.goal[0]), float(prog.goal[1]))
        self._nav_done = bool(prog.done)
        self.progress = prog

    @property
    def course_done(self) -> bool:
        """All waypoints reached (navigation on)."""
        return bool(self.opts.navigation and self._nav_done)

    @property
    def waypoints_reached(self) -> int:
        prog = getattr(self, "progress", None)
        return int(prog.reached) if prog is not None else 0

    def observation(self, state: RobotState, e: np.ndarray) -> np.ndarray:
        """``[d_wp, psi_wp, e]`` from the estimated pose and the current waypoint."""
        return waypoint_observation((float(state.position[0]), float(state.position[1]), state.yaw), self._goal, e)

    def sense(self) -> Sensed:
        """The first half of a tick: sensors -> estimate, error, navigation, observation (no action yet)."""
        sim, k = self.sim, self.tick
        t = wire_time(sim.time)              # the tick's time as the nodes read it from its stamps
        q, dq, _ = sim.joint_state()
        contacts, _ = sim.foot_contacts()
        if self.opts.state_source == "estimator":
            self.estimator.correct(t, q, dq, contacts)
        state = self._state()
        s = state.s
        if self._last_plan == -math.inf:     # no plan yet: the nodes' ramped default reference
            self._e_ref = self._ref = self._default_ref.at(t)
        e = tracking_error(s, desired_state(self._e_ref[0], self._e_ref[1], self.loc_cfg.desired.height))
        self._navigate(t, state)
        return Sensed(k, t, q, dq, contacts, state, e, self.observation(state, e))

    def act(self, sensed: Sensed, proposal: np.ndarray | None) -> TickRecord:
        """The second half: teacher and coordinator decide on ``proposal``, the legs act, physics runs."""
        k, t, state, e = sensed.tick, sensed.t, sensed.state, sensed.e
        s = state.s
        vx, wz = self._ref
        decision = None
        if self.teacher is not None and self.coordinator is not None:
            # the standby candidate (no patch active) is computed only where it is applied
            t_act = self.teacher.step(e, s, k, defer_standby=True)
            decision = self.coordinator.step(k, t, e, s, proposal, None, t_act)
            action: np.ndarray | None = decision.applied
            source, reason, certified = decision.source, decision.reason, decision.certified
        else:
            action = proposal
            source, reason, certified = ("student", "no_teacher", False) if proposal is not None else \
                ("model", "no_action", False)
        # the leg controller node reads its state from /state/odom, whose twist is in the body frame
        leg_state = replace(state, v_world=wire_velocity(state.quat_wxyz, state.v_world))
        targets, _diag = self.ctrl.step(t, leg_state, sensed.q, sensed.dq, sensed.contacts, action, vx, wz)
        self.last_leg = LegTick(targets, _diag, sensed.q, sensed.dq)
        power = self._command(targets)
        self._e_ref = self._ref
        return TickRecord(tick=k, t=t, s=s, e=e, obs=sensed.obs, applied=np.asarray(_diag["a_desired"], float).copy(),
                          source=source, reason=reason, certified=certified, vx_ref=vx, wz_ref=wz, power_w=power,
                          decision=decision)

    def stalled(self, t: float) -> bool:
        """True on a tick inside one of ``state_stalls`` (the estimator's output withheld)."""
        return _inside(t, self.opts.state_stalls)

    def _command(self, targets: Any) -> float:
        """Send joint targets, run physics to the next tick; the mean motor power (W)."""
        self.sim.submit_command(list(targets.names), targets.q, targets.dq, targets.kp, targets.kd, targets.tau_ff)
        power = self._advance()
        self.tick += 1
        return power

    def act_stopped(self, sensed: Sensed) -> TickRecord:
        """A tick after the attitude went stale: the stand pose on four feet (joint PD), nothing else asked."""
        power = self._command(self._stand)
        self.last_leg = None
        return TickRecord(tick=sensed.tick, t=sensed.t, s=sensed.state.s, e=sensed.e, obs=sensed.obs,
                          applied=np.zeros(6), source="model", reason="attitude_stale", certified=False,
                          vx_ref=0.0, wz_ref=0.0, power_w=power)

    def act_without_state(self, sensed: Sensed) -> TickRecord:
        """A tick of a stalled estimator: the leg controller alone, the model acceleration on its
        fallback state, nothing to the teacher or the coordinator."""
        assert self.fallback is not None
        state = self.fallback.state(sensed.t)
        assert state is not None, "a stall starts after the first tick (checked in __init__)"
        vx, wz = self._ref
        action = self.ctrl.model_action(state, vx, wz)
        targets, diag = self.ctrl.step(sensed.t, state, sensed.q, sensed.dq, sensed.contacts, action, vx, wz)
        self.last_leg = LegTick(targets, diag, sensed.q, sensed.dq)
        power = self._command(targets)
        return TickRecord(tick=sensed.tick, t=sensed.t, s=state.s, e=sensed.e, obs=sensed.obs,
                          applied=np.asarray(diag["a_desired"], float).copy(), source="model", reason="state_missing",
                          certified=False, vx_ref=vx, wz_ref=wz, power_w=power)

    def step(self) -> TickRecord:
        """One control tick (sense, plan, decide, act) and the physics steps up to the next one."""
        sensed = self.sense()
        if self.stopped_at is None and self.opts.state_source == "estimator" and self.estimator.attitude_stale(sensed.t):
            self.stopped_at = sensed.t
        if self.stopped_at is not None:
            return self.act_stopped(sensed)
        if self.fallback is not None:
            self.fallback.joints(sensed.t, sensed.q, sensed.dq, sensed.contacts)
            if self.stalled(sensed.t):
                return self.act_without_state(sensed)
            self.fallback.anchor(sensed.state)
        proposal = self.student.act(sensed.tick, sensed.t, sensed.obs) if self.student is not None else None
        return self.act(sensed, proposal)

    def _advance(self) -> float:
        """Physics up to the next control tick, feeding the IMU; the mean motor power (W)."""
        sim = self.sim
        n = sim.steps_per_tick
        qd_steps, tau_steps = self._qd_steps, self._tau_steps      # (n, 12): one row per physics step
        estimate = self.opts.state_source == "estimator"
        for i in range(n):
            sim.step(1)
            if estimate and sim.physics_steps % self._n_imu == 0:
                imu = sim.imu()
                stamp = wire_time(imu.stamp)
                if not (self.opts.imu_outages and _inside(stamp, self.opts.imu_outages)):
                    self.estimator.predict(stamp, imu.quat_wxyz, imu.gyro, imu.acc)
                    if self.fallback is not None:
                        self.fallback.imu(stamp, imu.quat_wxyz, imu.gyro, imu.acc)
            qd_steps[i], tau_steps[i] = sim.joint_velocity_torque()
        p = 0.0
        for sample in motor_power_samples(tau_steps, qd_steps).tolist():   # summed in step order
            p += sample
        return p / n

    # -- a whole episode -------------------------------------------------------------------
    def run_episode(self, seed: int | None = None, max_time_s: float | None = None, keep_records: bool = True,
                    on_tick: Callable[[TickRecord, dict[str, Any]], None] | None = None) -> EpisodeResult:
        """Reset (to ``seed``) and run until the course is done, a fall, or the time limit.

        ``on_tick(record, info)`` follows every tick; ``info``: ``collision`` (this tick), ``reached``
        (waypoints so far), ``goal`` (course done), ``fell`` (the robot is down after this tick),
        ``last`` (the episode ends here) and ``goal_xy`` (the current waypoint, or None)."""
        if seed is not None:
            self.reset(seed)
        res = EpisodeResult(seed=self.sim.seed, waypoints_total=len(self.nav_cfg.waypoints.waypoints))
        limit = self.opts.max_time_s if max_time_s is None else max_time_s
        w0 = time.perf_counter()
        hits: set[str] = set()
        fell = self.sim.fallen()
        while True:
            if fell:
                res.fell, res.fall_time, res.stop_reason = True, self.sim.time, "fall"
                break
            if self.opts.stop_when_done and self.course_done:
                res.done, res.stop_reason = True, "done"
                break
            if self.sim.time >= limit - 1e-9:
                res.stop_reason = "time_limit"
                break
            rec = self.step()
            now_hits = self.sim.body_collisions()
            hits.update(now_hits)
            res.ticks += 1
            res.energy_j += rec.power_w * self.sim.steps_per_tick * self.sim.dt
            if rec.source in ("teacher", "standstill"):
                res.teacher_ticks += 1
                res.certified_ticks += int(rec.certified)
            if rec.decision is not None and rec.decision.new_patch:
                res.patches += 1
            if keep_records:
                res.records.append(rec)
            fell = self.sim.fallen()
            if on_tick is not None:
                goal = self.course_done
                last = fell or (goal and self.opts.stop_when_done) or self.sim.time >= limit - 1e-9
                on_tick(rec, {"collision": bool(now_hits), "reached": self.waypoints_reached,
                              "goal": goal, "fell": fell, "last": last, "goal_xy": self._goal})
        res.sim_time = self.sim.time
        res.wall_time = time.perf_counter() - w0
        res.collisions = sorted(hits)
        res.collided = bool(hits)
        res.waypoints_reached = self.waypoints_reached
        return res
