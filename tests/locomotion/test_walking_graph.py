"""Walking across processes over DDS: sim bridge (lockstep) + leg controller node, model action.

The state comes from the privileged ground truth here (the estimator has its own tests); the
velocity reference comes from this test (a pure pursuit over the course, or a turn command).
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Callable

import numpy as np
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from std_srvs.srv import SetBool

from ros_graph import nodes, probe
from rtl_common.ros_convert import odom_arrays, seconds_of
from rtl_locomotion.state import quat_to_rpy
from rtl_sim_bridge.world import generate_world, load_world_config
from walk_routes import clear_route

ARTIFACTS = Path(os.environ.get("RTL_TEST_ARTIFACTS", Path(__file__).resolve().parents[2] / "build" / "test-artifacts"))
VX = 0.4


def _run(world: str, seconds: float, reference: Callable[[float, np.ndarray, float], tuple[float, float]] | None,
         seed: int = 0) -> dict[str, np.ndarray]:
    """Walk for ``seconds`` of sim time; return ground-truth time series (t, pos, rpy, v_heading, w_body)."""
    params = {"mode": "lockstep", "world": world, "seed": seed,
              "overrides": "{start_paused: true, camera_enabled: false}"}
    with nodes(("sim_bridge", "rtl_sim_bridge.bridge_node", params),
               ("leg_controller", "rtl_locomotion.leg_controller_node",
                {"state_topic": "/sim/ground_truth/odom", "action_source": "model",
                 "wait_for_reference": reference is not None,
                 "action_wait_s": 2.0})) as procs, probe() as p:  # the reference comes from this test process
        pub = p.create_publisher(TwistStamped, "/nav/reference", 10)

        def on_odom(msg: Odometry) -> None:
            if reference is None:
                return
            pos, quat, _, _ = odom_arrays(msg)
            t = seconds_of(msg.header.stamp)
            vx, wz = reference(t, pos, float(quat_to_rpy(quat)[2]))
            ref = TwistStamped()
            ref.header.stamp = msg.header.stamp
            ref.twist.linear.x, ref.twist.angular.z = vx, wz
            pub.publish(ref)

        p.listen("/sim/ground_truth/odom", Odometry)
        p.create_subscription(Odometry, "/sim/ground_truth/odom", on_odom, 100)
        pause = p.create_client(SetBool, "/sim/pause")
        assert p.spin_until(lambda: pause.service_is_ready() and p.count_publishers("/joint_commands") >= 1
                            and (reference is None or pub.get_subscription_count() >= 1), 30.0, procs)
        pause.call_async(SetBool.Request(data=False))
        odom = p.msgs["/sim/ground_truth/odom"]
        done = p.spin_until(lambda: odom and seconds_of(odom[-1].header.stamp) >= seconds - 1e-6,
                            seconds * 6 + 30.0, procs)
        assert done, f"run stopped at {seconds_of(odom[-1].header.stamp) if odom else 0:.2f} s"
        msgs = list(odom)
    t = np.array([seconds_of(m.header.stamp) for m in msgs])
    arrays = [odom_arrays(m) for m in msgs]
    pos = np.array([a[0] for a in arrays])
    rpy = np.array([quat_to_rpy(a[1]) for a in arrays])
    v_world = np.array([a[2] for a in arrays])
    c, s = np.cos(rpy[:, 2]), np.sin(rpy[:, 2])
    v_heading = np.stack([c * v_world[:, 0] + s * v_world[:, 1], -s * v_world[:, 0] + c * v_world[:, 1]], axis=1)
    w_body = np.array([a[3] for a in arrays])
    return {"t": t, "pos": pos, "rpy": rpy, "v_heading": v_heading, "w_body": w_body}


def _no_fall(run: dict[str, np.ndarray], ground: Callable[[float, float], float] | None = None) -> None:
    h = run["pos"][:, 2] - (np.array([ground(x, y) for x, y in run["pos"][:, :2]]) if ground else 0.0)
    tilt = np.abs(run["rpy"][:, :2]).max()
    assert h.min() > 0.15 and tilt < 1.0, f"fall: min height {h.min():.3f} m, max tilt {tilt:.2f} rad"


def _plot(run: dict[str, np.ndarray], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    ax1.plot(run["t"], run["v_heading"][:, 0], lw=0.8, label="vx (heading frame)")
    ax1.axhline(VX, color="k", ls="--", lw=0.8, label="vx_d = 0.4")
    ax1.set_ylabel("m/s")
    ax1.legend(loc="lower right")
    ax2.plot(run["t"], run["pos"][:, 2], lw=0.8, label="h")
    ax2.axhline(0.30, color="k", ls="--", lw=0.8, label="h_d = 0.30")
    ax2.set_ylabel("m")
    ax2.set_xlabel("sim time (s)")
    ax2.legend(loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def test_trots_60_s_on_flat_ground_tracking_vx_and_h() -> None:
    run = _run("flat", 60.0, reference=None)
    _no_fall(run)
    steady = run["t"] >= 2.0
    e_vx = np.abs(run["v_heading"][steady, 0] - VX).mean()
    e_h = np.abs(run["pos"][steady, 2] - 0.30).mean()
    _plot(run, ARTIFACTS / "walking_flat_60s.png",
          f"flat, model action, 60 s: mean |e_vx| {e_vx:.3f} m/s, mean |e_h| {e_h:.3f} m")
    print(f"flat 60 s: mean |e_vx| {e_vx:.3f} m/s, mean |e_h| {e_h:.4f} m, distance {run['pos'][-1, 0]:.1f} m")
    assert e_vx <= 0.1, f"mean |e_vx| {e_vx:.3f} m/s"
    assert e_h <= 0.03, f"mean |e_h| {e_h:.3f} m"
    assert run["pos"][-1, 0] > 0.6 * VX * 58.0, "it must actually walk forward"


def _course_pursuit(waypoints: list[tuple[float, float]]) -> Callable[[float, np.ndarray, float], tuple[float, float]]:
    """Pure pursuit over the course's waypoints, then back to the start: (vx, wz) with wz ramped."""
    route = list(waypoints) + list(reversed(waypoints[:-1])) + [(0.0, 0.0)]
    state = {"i": 0, "wz": 0.0, "t": 0.0}

    def reference(t: float, pos: np.ndarray, yaw: float) -> tuple[float, float]:
        while state["i"] < len(route) - 1 and math.dist(pos[:2], route[state["i"]]) < 0.5:
            state["i"] += 1
        gx, gy = route[state["i"]]
        err = math.atan2(gy - pos[1], gx - pos[0]) - yaw
        err = math.atan2(math.sin(err), math.cos(err))
        wz = float(np.clip(1.5 * err, -0.5, 0.5))
        step = 1.0 * max(0.0, t - state["t"])  # <= 1 rad/s^2 of sim time (a repeated tick adds nothing)
        state["wz"] += float(np.clip(wz - state["wz"], -step, step))
        state["t"] = max(state["t"], t)
        return (VX if abs(err) < 1.0 else 0.1), state["wz"]

    return reference


def test_walks_60_s_on_the_wild_course_rough_ground_without_falling() -> None:
    world = generate_world(load_world_config("wild"), 0)
    # the route past every waypoint that keeps clear of rocks, trees and the icy patches (the
    # trot on ice is covered separately); pushes stay on
    route = [tuple(p) for p in clear_route(world)[::3]]
    run = _run("wild", 60.0, reference=_course_pursuit(route))
    _no_fall(run, world.ground_height)
    travelled = np.sum(np.linalg.norm(np.diff(run["pos"][:, :2], axis=0), axis=1))
    max_x = run["pos"][:, 0].max()
    print(f"wild 60 s: travelled {travelled:.1f} m, max x {max_x:.1f} m, "
          f"max |roll|, |pitch| {np.abs(run['rpy'][:, :2]).max():.2f} rad")
    assert max_x > 3.0, "it must reach the rough ground beyond the flat start (x > 1.5 m)"
    assert travelled > 0.5 * VX * 60.0


def _turn(wz_cmd: float) -> Callable[[float, np.ndarray, float], tuple[float, float]]:
    def reference(t: float, pos: np.ndarray, yaw: float) -> tuple[float, float]:
        return VX, wz_cmd * min(1.0, max(0.0, (t - 1.0) / 1.0))  # 1 s ramp starting at t = 1 s
    return reference


def test_turns_at_plus_and_minus_half_rad_per_s() -> None:
    for wz_cmd in (0.5, -0.5):
        run = _run("flat", 10.0, reference=_turn(wz_cmd))
        _no_fall(run)
        hold = run["t"] >= 3.0
        yaw = np.unwrap(run["rpy"][hold, 2])
        rate = (yaw[-1] - yaw[0]) / (run["t"][hold][-1] - run["t"][hold][0])
        print(f"wz_ref {wz_cmd:+.1f}: mean yaw rate {rate:+.3f} rad/s ({rate / wz_cmd:.0%})")
        assert abs(rate - wz_cmd) <= 0.3 * abs(wz_cmd), f"yaw rate {rate:.3f} for command {wz_cmd}"
