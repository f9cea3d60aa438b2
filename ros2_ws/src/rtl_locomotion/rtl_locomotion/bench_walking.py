"""In-process walking loop and the walking benchmark (ROS-free).

:func:`walk` runs the real ``Simulator`` with a :class:`LegController` in one process, using the
simulator's ground truth as the state estimate. That is privileged information: it is for tests
and benchmarks only (the system proper gets its state from the estimator).

:func:`bench_leg_controller` records realistic inputs from such a walk, then times, on the same
recorded inputs and in the same run: the stance QP (OSQP), the closed-form least-squares
alternative, and one full controller tick. ``python -m rtl_locomotion.bench_walking`` prints it.
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from rtl_locomotion.leg_controller import LegController
from rtl_locomotion.locomotion_config import LocomotionConfig, load_locomotion_config
from rtl_locomotion.state import RobotState, desired_state, rot_z, tracking_error
from rtl_sim_bridge.go2_model import load_robot_config
from rtl_sim_bridge.sim_config import load_sim_config
from rtl_sim_bridge.simulator import Simulator

Command = Callable[[float, RobotState], tuple[float, float]]


@dataclass
class WalkLog:
    """Per-tick record of an in-process walk (arrays over ticks)."""

    t: list[float] = field(default_factory=list)
    s: list[np.ndarray] = field(default_factory=list)
    e: list[np.ndarray] = field(default_factory=list)
    position: list[np.ndarray] = field(default_factory=list)
    vx_ref: list[float] = field(default_factory=list)
    wz_ref: list[float] = field(default_factory=list)
    qp_status: list[str] = field(default_factory=list)
    solve_time: list[float] = field(default_factory=list)
    tick_time: list[float] = field(default_factory=list)
    action_used: list[str] = field(default_factory=list)
    inputs: list[tuple[Any, ...]] = field(default_factory=list)
    fallen: bool = False
    fall_time: float | None = None
    stop_reason: str = ""
    rejected: int = 0
    wall_time: float = 0.0
    sim_time: float = 0.0

    def arr(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name))


def constant_command(vx: float, wz: float = 0.0, ramp_s: float = 0.0) -> Command:
    """(vx_ref, wz_ref) ramped linearly from 0 over ``ramp_s`` seconds."""
    def cmd(t: float, state: RobotState) -> tuple[float, float]:
        k = 1.0 if ramp_s <= 0.0 else min(1.0, t / ramp_s)
        return vx * k, wz * k
    return cmd


def make_sim(world: str = "flat", seed: int = 0, **overrides: Any) -> Simulator:
    """A camera-less Simulator for in-process walking."""
    cfg = load_sim_config(overrides={"world": world, "seed": seed, "camera_enabled": False, **overrides})
    return Simulator(cfg)


def walk(sim: Simulator, ctrl: LegController, duration: float, command: Command,
         stop: Callable[[Simulator, RobotState], str] | None = None, record_inputs: bool = False,
         log_every: int = 1) -> WalkLog:
    """Walk for ``duration`` s of sim time with the model acceleration as the action.

    ``command(t, state)`` gives (vx_ref, wz_ref); ``stop(sim, state)`` may end the walk early
    by returning a reason. Stops at a fall.
    """
    log = WalkLog()
    n_ticks = int(round(duration / ctrl.cfg.control_period))
    names = list(ctrl.names)
    w0 = time.perf_counter()
    for k in range(n_ticks):
        state = RobotState.from_ground_truth(sim.ground_truth())
        if sim.fallen():
            log.fallen, log.fall_time, log.stop_reason = True, sim.time, "fall"
            break
        if stop is not None:
            reason = stop(sim, state)
            if reason:
                log.stop_reason = reason
                break
        q, dq, _ = sim.joint_state()
        contacts, _ = sim.foot_contacts()
        vx, wz = command(sim.time, state)
        t0 = time.perf_counter()
        action = ctrl.model_action(state, vx, wz)
        targets, diag = ctrl.step(sim.time, state, q, dq, contacts, action, vx, wz)
        dt = time.perf_counter() - t0
        if record_inputs:
            log.inputs.append((sim.time, copy.deepcopy(state), q.copy(), dq.copy(), contacts.copy(), action.copy(),
                               vx, wz))
        if sim.submit_command(names, targets.q, targets.dq, targets.kp, targets.kd, targets.tau_ff):
            log.rejected += 1
        if k % log_every == 0:
            s = state.s
            log.t.append(sim.time)
            log.s.append(s)
            log.e.append(tracking_error(s, desired_state(vx, wz, ctrl.cfg)))
            log.position.append(state.position.copy())
            log.vx_ref.append(vx)
            log.wz_ref.append(wz)
            log.qp_status.append(diag["qp_status"])
            log.solve_time.append(diag["solve_time_s"])
            log.tick_time.append(dt)
            log.action_used.append(diag["action_used"])
        sim.step(sim.steps_per_tick)
    log.wall_time = time.perf_counter() - w0
    log.sim_time = sim.time
    return log


def densify(path: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline resampled with at most ``spacing`` m between points (vertices kept)."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out += [a + (b - a) * k / n for k in range(1, n + 1)]
    return np.array(out)


def path_command(path: np.ndarray, vx: float, lookahead: float, k_yaw: float, wz_max: float,
                 wz_rate: float, period: float, ramp_s: float = 1.0, goal_tolerance: float = 0.3,
                 spacing: float = 0.05) -> Command:
    """Pure pursuit along a polyline ``path`` (N, 2), world m (resampled every ``spacing`` m).

    The target is the first path point at least ``lookahead`` m ahead of the closest point
    (progress along the path never goes back); wz = clip(k_yaw * heading error, +-wz_max),
    changed by at most ``wz_rate`` rad/s per second; vx ramps in over ``ramp_s`` s and is
    scaled by max(0, cos(heading error)). Within ``goal_tolerance`` of the end it commands
    (0, 0): trotting in place.
    """
    pts = densify(np.asarray(path, dtype=float).reshape(-1, 2), spacing)
    st = {"i": 0, "wz": 0.0}

    def cmd(t: float, state: RobotState) -> tuple[float, float]:
        xy = np.asarray(state.position[:2], dtype=float)
        window = pts[st["i"]:]
        st["i"] += int(np.argmin(np.linalg.norm(window - xy, axis=1)))
        if np.linalg.norm(pts[-1] - xy) < goal_tolerance:
            target_wz, v = 0.0, 0.0
        else:
            ahead = (np.linalg.norm(pts[st["i"]:] - xy, axis=1) >= lookahead) & (np.arange(len(pts) - st["i"]) > 0)
            k = st["i"] + (int(np.argmax(ahead)) if ahead.any() else len(pts) - 1 - st["i"])
            d = pts[k] - xy
            err = float(np.arctan2(d[1], d[0]) - state.yaw)
            err = float(np.arctan2(np.sin(err), np.cos(err)))
            target_wz = float(np.clip(k_yaw * err, -wz_max, wz_max))
            v = vx * min(1.0, t / ramp_s if ramp_s > 0 else 1.0) * max(0.0, float(np.cos(err)))
        step = wz_rate * period
        st["wz"] += float(np.clip(target_wz - st["wz"], -step, step))
        return v, st["wz"]
    return cmd


def _percentiles(x: list[float]) -> dict[str, float]:
    a = np.asarray(x)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99))}


def bench_leg_controller(n: int = 500, cfg: LocomotionConfig | None = None, vx: float = 0.4,
                         wz: float = 0.3) -> dict[str, Any]:
    """p50/p99 (s) of the QP solve, the closed-form alternative and one full tick.

    Records ``n`` realistic ticks (flat world, trotting at vx with a turn at wz), then replays
    the recorded inputs through each part in the same run.
    """
    cfg = cfg or load_locomotion_config()
    robot = load_robot_config()
    sim = make_sim("flat")
    ctrl = LegController(cfg, robot)
    half = n * cfg.control_period / 2.0

    def cmd(t: float, state: RobotState) -> tuple[float, float]:
        return vx * min(1.0, t), (wz * min(1.0, t - half) if t > half else 0.0)

    log = walk(sim, ctrl, n * cfg.control_period, cmd, record_inputs=True)
    inputs = log.inputs
    # stance problems as the controller posed them
    replay = LegController(cfg, robot)
    problems = []
    for t, state, q, dq, contacts, action, v, w in inputs:
        _, diag = replay.step(t, state, q, dq, contacts, action, v, w)
        kin = replay.kin
        com = kin.com_offset if cfg.body.com_from_model else np.zeros(3)
        r_body = state.rotation
        r_action = r_body if cfg.stance.action_frame == "body" else rot_z(state.yaw)
        problems.append((kin.foot_pos - com, np.asarray(action), diag["stance_mask"], r_action, r_body))
    qp_times, lsq_times, tick_times = [], [], []
    for r, a, mask, ra, rb in problems:
        t0 = time.perf_counter()
        replay.qp.solve(r, a, mask, ra, rb)
        qp_times.append(time.perf_counter() - t0)
    for r, a, mask, ra, rb in problems:
        t0 = time.perf_counter()
        replay.lsq.solve(r, a, mask, ra, rb)
        lsq_times.append(time.perf_counter() - t0)
    tick_ctrl = LegController(cfg, robot)
    for t, state, q, dq, contacts, action, v, w in inputs:
        t0 = time.perf_counter()
        tick_ctrl.step(t, state, q, dq, contacts, action, v, w)
        tick_times.append(time.perf_counter() - t0)
    return {"n": len(problems), "fallen": log.fallen, "qp": _percentiles(qp_times),
            "lsq": _percentiles(lsq_times), "tick": _percentiles(tick_times),
            "sim_speed": log.sim_time / max(log.wall_time, 1e-9)}


def main() -> None:
    res = bench_leg_controller()
    print(f"leg controller benchmark ({res['n']} recorded ticks, flat world, fallen={res['fallen']})")
    for key, label in (("qp", "stance QP (OSQP)"), ("lsq", "closed-form LSQ + clip"), ("tick", "full tick")):
        p = res[key]
        print(f"  {label:24s} p50 {p['p50'] * 1e6:8.1f} us   p99 {p['p99'] * 1e6:8.1f} us")
    print(f"  recording loop ran {res['sim_speed']:.1f}x real time")


if __name__ == "__main__":
    main()
