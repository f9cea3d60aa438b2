"""The controller's own kinematic copy of the Go2 (ROS-free).

A private ``mujoco.MjModel`` built from ``robot_only_mjcf(cfg)``, fed ONLY with measured joint
angles and the estimated base orientation (never the simulator's model or data). Base position
is kept at the origin: every output is relative to the base origin, in world-aligned axes.

Outputs after :meth:`KinematicModel.update`:

- ``foot_pos`` (4, 3): foot-sphere centres relative to the base origin, world axes, m.
- ``foot_jac`` (4, 3, 3): d foot_pos[i] / d q_leg_i (the leg's hip, thigh, calf angles), world axes.
- ``com_offset`` (3,): whole-robot centre of mass relative to the base origin, world axes, m.
- ``gravity_torques`` (12,): joint torques that hold each leg's links against gravity with the
  base fixed, N m (JOINT_NAMES order): tau_j = M_j g (axis_j x (c_j - anchor_j)) . z_up, with
  M_j, c_j the mass and CoM of the subtree moved by joint j.
"""
from __future__ import annotations

import mujoco
import numpy as np

from rtl_sim_bridge.go2_model import FOOT_SITES, JOINT_NAMES, Go2Config, robot_only_mjcf


class KinematicModel:
    """Kinematics, foot Jacobians and leg gravity torques from a private MuJoCo model."""

    def __init__(self, cfg: Go2Config, gravity: float) -> None:
        self.model = mujoco.MjModel.from_xml_string(robot_only_mjcf(cfg))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.gravity = float(gravity)
        jids = np.array([m.joint(name).id for name in JOINT_NAMES])
        self._jids = jids
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self._vadr = np.array([m.jnt_dofadr[j] for j in jids])
        self._jbody = np.array([m.jnt_bodyid[j] for j in jids])
        self._jmass = np.array([m.body_subtreemass[b] for b in self._jbody])
        self._sites = [m.site(name).id for name in FOOT_SITES]
        self._base = m.body("base").id
        self.total_mass = float(m.body_subtreemass[self._base])
        self._jacp = np.zeros((3, m.nv))
        self.foot_pos = np.zeros((4, 3))
        self.foot_jac = np.zeros((4, 3, 3))
        self.com_offset = np.zeros(3)
        self.gravity_torques = np.zeros(12)

    def update(self, quat_wxyz: np.ndarray, q: np.ndarray) -> None:
        """Recompute all outputs for base orientation ``quat_wxyz`` and joint angles ``q`` (12,)."""
        m, d = self.model, self.data
        d.qpos[0:3] = 0.0
        d.qpos[3:7] = quat_wxyz
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        base = d.xpos[self._base]
        for i, sid in enumerate(self._sites):
            self.foot_pos[i] = d.site_xpos[sid] - base
            mujoco.mj_jacSite(m, d, self._jacp, None, sid)
            self.foot_jac[i] = self._jacp[:, self._vadr[3 * i:3 * i + 3]]
        self.com_offset[:] = d.subtree_com[self._base] - base
        arm = d.subtree_com[self._jbody] - d.xanchor[self._jids]
        axis = d.xaxis[self._jids]
        # (axis x arm) . z = axis_x arm_y - axis_y arm_x
        self.gravity_torques[:] = self._jmass * self.gravity * (axis[:, 0] * arm[:, 1] - axis[:, 1] * arm[:, 0])

    def joint_jacobian(self) -> np.ndarray:
        """Stacked foot Jacobian (12, 12): rows foot i xyz, columns JOINT_NAMES (block diagonal)."""
        out = np.zeros((12, 12))
        for i in range(4):
            out[3 * i:3 * i + 3, 3 * i:3 * i + 3] = self.foot_jac[i]
        return out
