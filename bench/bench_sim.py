"""Simulator and bridge benchmarks: bare physics vs. the simulator with sensors vs. the bridge
over DDS in lockstep with a trivial controller, all measured side by side in one run."""
from __future__ import annotations

import time

import mujoco
import numpy as np

from rtl_locomotion.joint_hold import hold_targets, load_joint_hold_config
from rtl_sim_bridge.depth_camera import bench_depth_camera
from rtl_sim_bridge.sim_config import load_sim_config
from rtl_sim_bridge.simulator import Simulator

SIM_SECONDS = 10.0


def _hold_sim(camera: bool) -> tuple[Simulator, object]:
    sim = Simulator(load_sim_config(overrides={"world": "wild", "camera_enabled": camera}))
    return sim, hold_targets(load_joint_hold_config(), sim.robot_cfg)


def bare_physics_steps_per_s(seconds: float = SIM_SECONDS) -> float:
    """`mj_step` alone on the wild-world model, robot standing under a PD hold whose torques are
    refreshed once per control tick (the cheapest possible controller)."""
    sim, t = _hold_sim(camera=False)
    m, d = sim.model, sim.data
    n_ticks = int(seconds * sim.cfg.rates.control_hz)
    t0 = time.perf_counter()
    for _ in range(n_ticks):
        q, dq = d.qpos[sim._qadr], d.qvel[sim._vadr]
        d.ctrl[sim._act] = np.clip(t.kp * (t.q - q) - t.kd * dq, -sim.limits.torque, sim.limits.torque)
        for _ in range(sim.steps_per_tick):
            mujoco.mj_step(m, d)
    return n_ticks * sim.steps_per_tick / (time.perf_counter() - t0)


def simulator_steps_per_s(seconds: float = SIM_SECONDS) -> float:
    """The in-process Simulator with the motor model every step and every sensor read at its rate."""
    sim, t = _hold_sim(camera=True)
    r = sim.cfg.rates
    every_imu = sim._steps_for(r.imu_hz)
    every_cam = sim._steps_for(sim.cfg.camera.rate_hz)
    n_ticks = int(seconds * r.control_hz)
    names = list(t.names)
    t0 = time.perf_counter()
    for _ in range(n_ticks):
        sim.submit_command(names, t.q, t.dq, t.kp, t.kd, t.tau_ff)
        for _ in range(sim.steps_per_tick):
            sim.step()
            if sim.physics_steps % every_imu == 0:
                sim.imu()
        sim.joint_state()
        sim.foot_contacts()
        sim.ground_truth()
        if sim.physics_steps % every_cam == 0:
            sim.camera_points()
    return n_ticks * sim.steps_per_tick / (time.perf_counter() - t0)


def bridge_lockstep(seconds: float = SIM_SECONDS) -> dict[str, float]:
    """Bridge + joint-hold node as separate processes over DDS, lockstep: sim s per wall s."""
    from rtl_common.dds import confine

    confine()
    import rclpy
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import SetBool

    from rtl_common.processes import NodeProcess, stop_all

    procs = [NodeProcess("sim_bridge", "rtl_sim_bridge.bridge_node",
                         {"mode": "lockstep", "overrides": "{start_paused: true}"}),
             NodeProcess("joint_hold", "rtl_locomotion.joint_hold_node")]
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bench_probe", context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    clock: list[float] = []
    node.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec + m.clock.nanosec * 1e-9), 10)
    try:
        client = node.create_client(SetBool, "/sim/pause")
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (
                client.service_is_ready() and node.count_publishers("/joint_commands") >= 1):
            ex.spin_once(timeout_sec=0.05)
        fut = client.call_async(SetBool.Request(data=False))
        while not fut.done():
            ex.spin_once(timeout_sec=0.05)
        t0 = time.monotonic()
        while not clock or clock[-1] < 0.5:  # warm-up
            ex.spin_once(timeout_sec=0.05)
        s0, t0 = clock[-1], time.monotonic()
        while clock[-1] < s0 + seconds and time.monotonic() - t0 < 20 * seconds:
            ex.spin_once(timeout_sec=0.05)
        wall = time.monotonic() - t0
        sim_s = clock[-1] - s0
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        stop_all(procs)
    rtf = sim_s / wall
    return {"real_time_factor": rtf, "physics_steps_per_s": rtf * 500.0}


def depth_camera_ms() -> dict[str, float]:
    sim, _ = _hold_sim(camera=True)
    return bench_depth_camera(sim.model, sim.data, sim.cfg.camera)


def run(report) -> None:
    bare = bare_physics_steps_per_s()
    report("physics: bare mj_step (wild world, standing)", f"{bare:,.0f} steps/s", "reference")
    simu = simulator_steps_per_s()
    report("physics: Simulator + motor model + all sensors", f"{simu:,.0f} steps/s",
           f"{simu / bare:.2f} x bare")
    br = bridge_lockstep()
    report("bridge over DDS, lockstep, joint-hold node", f"{br['physics_steps_per_s']:,.0f} steps/s",
           f"{br['physics_steps_per_s'] / bare:.2f} x bare (target >= 0.5)")
    report("bridge over DDS, lockstep, real-time factor", f"{br['real_time_factor']:.2f} x real time",
           "target >= 5")
    cam = depth_camera_ms()
    for key, value in cam.items():
        report(f"depth camera: {key}", f"{value:.2f}" if isinstance(value, float) else str(value), "")
