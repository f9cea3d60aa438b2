"""``Simulator.foot_wrench``: the feet's contact forces summed, and their moment about the robot's CoM."""
from __future__ import annotations

import numpy as np

from rtl_locomotion.joint_hold import hold_targets, load_joint_hold_config
from rtl_sim_bridge.sim_config import load_sim_config
from rtl_sim_bridge.simulator import Simulator


def _standing(push_n: float = 0.0) -> Simulator:
    sim = Simulator(load_sim_config(overrides={"world": "flat", "camera_enabled": False, "pushes": False}))
    hold = hold_targets(load_joint_hold_config(), sim.robot_cfg)
    for _ in range(int(round(1.5 / sim.dt))):          # settle on four feet under a joint hold
        if push_n:
            sim.data.xfrc_applied[sim._base, :3] = (push_n, 0.0, 0.0)
        sim.submit_command(list(hold.names), hold.q, hold.dq, hold.kp, hold.kd, hold.tau_ff)
        sim.step(1)
    return sim


def test_standing_the_feet_carry_the_weight_with_no_moment() -> None:
    sim = _standing()
    weight = float(sim.model.body_subtreemass[sim._base]) * 9.81
    w = sim.foot_wrench()
    assert abs(w[2] - weight) < 0.02 * weight, (w, weight)
    assert np.abs(w[:2]).max() < 2.0 and np.abs(w[3:]).max() < 1.5, w


def test_a_steady_push_is_balanced_by_the_feet() -> None:
    """A 20 N forward push at the base's centre of mass, held: in equilibrium the feet push back with
    -20 N along x, and their moment about the robot's CoM cancels the push's (the friction below the
    CoM and the shifted normal forces together)."""
    sim = _standing(push_n=20.0)
    w = sim.foot_wrench()
    push = np.array([20.0, 0.0, 0.0])
    arm = sim.data.xipos[sim._base] - sim.data.subtree_com[sim._base]
    assert abs(w[0] + 20.0) < 0.5, w
    np.testing.assert_allclose(w[3:], -np.cross(arm, push), atol=0.05)
    assert np.linalg.norm(np.cross(arm, push)) > 0.3          # the push's own moment is not negligible
