"""Closed loop in one process: the real Simulator + LegController, model acceleration as the action.

The state estimate here is the simulator's ground truth (privileged; only for these in-process
tests, the system proper gets its state from the estimator). Long tests are named
``test_closed_loop_*``; each runs 12-60 s of sim time (a few seconds of wall time).

Wild world: the robot follows a route from the origin past every course waypoint that keeps
0.45 m clear of static obstacles and of the icy patches (walk_routes.py), steered with wz_ref by pure
pursuit (|wz| <= 0.5 rad/s, rate-limited to 1 rad/s^2); at the end of the route it trots in
place until 60 s. The ice is avoided on purpose: the walking layer assumes mu 0.7 and does not
yet walk on the mu 0.1 patches.
"""
from __future__ import annotations

import numpy as np
import pytest

from walk_routes import clear_route
from rtl_locomotion.bench_walking import WalkLog, constant_command, make_sim, path_command, walk
from rtl_locomotion.leg_controller import LegController
from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_sim_bridge.go2_model import load_robot_config

STARTUP_S = 2.0


def _controller() -> LegController:
    return LegController(load_locomotion_config(), load_robot_config())


def _summary(name: str, log: WalkLog) -> dict:
    t, e = log.arr("t"), log.arr("e")
    m = t > STARTUP_S
    out = {
        "mean_abs_e_vx": float(np.abs(e[m, 4]).mean()),
        "mean_abs_e_h": float(np.abs(e[m, 0]).mean()),
        "max_abs_roll": float(np.abs(log.arr("s")[m, 1]).max()),
        "tick_p99_ms": float(np.percentile(log.arr("tick_time"), 99) * 1e3),
        "qp_p99_ms": float(np.percentile(log.arr("solve_time"), 99) * 1e3),
        "sim_speed_x": log.sim_time / max(log.wall_time, 1e-9),
    }
    print(f"\n{name}: " + ", ".join(f"{k}={v:.4g}" for k, v in out.items()))
    return out


def _common_checks(log: WalkLog, duration: float) -> None:
    assert not log.fallen, f"fell at t = {log.fall_time} s"
    assert log.sim_time == pytest.approx(duration, abs=0.05)
    assert log.rejected == 0                               # every command passed the bridge's validation
    assert set(log.action_used) == {"given"}               # the model action is always valid
    ok = sum(s in ("solved", "solved inaccurate") for s in log.qp_status)
    assert ok >= 0.99 * len(log.qp_status)


def test_closed_loop_flat_trot_60s() -> None:
    sim = make_sim("flat")
    log = walk(sim, _controller(), 60.0, constant_command(0.4, 0.0, ramp_s=1.0))
    _common_checks(log, 60.0)
    s = _summary("flat 0.4 m/s", log)
    assert s["mean_abs_e_vx"] <= 0.1
    assert s["mean_abs_e_h"] <= 0.03


def test_closed_loop_wild_course_60s() -> None:
    sim = make_sim("wild", seed=0)
    route = clear_route(sim.world)
    cfg = load_locomotion_config()
    cmd = path_command(route, vx=0.4, lookahead=0.6, k_yaw=1.5, wz_max=0.5, wz_rate=1.0, period=cfg.control_period)
    statics = {o.name for o in sim.world.static_obstacles}
    hits: set[str] = set()

    def watch(sim_, state) -> str:
        hits.update(sim_.body_collisions())
        return ""

    log = walk(sim, LegController(cfg, load_robot_config()), 60.0, cmd, stop=watch)
    _common_checks(log, 60.0)
    _summary("wild seed 0", log)
    pos = log.arr("position")
    assert np.linalg.norm(pos[-1, :2] - route[-1]) < 1.0          # walked the whole rough course
    assert pos[:, 0].max() > 10.0
    assert not (hits & statics), f"body hit a rock or tree: {hits & statics}"
    hf = sim.world.hfield
    assert hf is not None and np.all(pos[:, 0] > hf.origin[0]) and np.all(pos[:, 0] < 15.0)


@pytest.mark.parametrize("wz", [0.5, -0.5])
def test_closed_loop_turning(wz: float) -> None:
    sim = make_sim("flat")
    log = walk(sim, _controller(), 12.0, constant_command(0.4, wz, ramp_s=1.0))
    _common_checks(log, 12.0)
    t, s = log.arr("t"), log.arr("s")
    m = t > 3.0
    ratio = float(s[m, 9].mean() / wz)
    print(f"\nturning wz_ref={wz}: mean yaw rate ratio {ratio:.3f}")
    assert abs(ratio - 1.0) <= 0.3
