"""Leg controller: desired CoM acceleration -> joint commands, one call per control tick (ROS-free).

Per tick (50 Hz):

1. Action check: a finite (6,) array inside A is used as given ("given"); anything else (NaN,
   inf, wrong shape, outside A) is replaced by the model acceleration ("model") and reported;
   an invalid action is never executed (if even the model acceleration is not finite, e.g.
   from a NaN state, the zero acceleration is used: "zero").
2. Kinematic copy (kinematics.py) from the measured joint angles and estimated orientation:
   foot positions, foot Jacobians, CoM offset, leg gravity torques.
3. Gait (gait.py) with contact-state correction: which feet are loaded (STANCE, EARLY, HOLD,
   LOST) and which swing (SWING, LATE).
4. Loaded feet: forces f from the QP (stance_qp.py; or the closed form, ``stance.solver: lsq``);
   ``tau_ff = -J' f + g_leg + joint damping/friction compensation``, kp = 0, kd = ``stance.kd``;
   a LOST foot (loaded, contact lost) also gets the swing PD towards its last contact point.
5. Swing feet (SWING, LATE): Raibert foothold, swing trajectory, IK (swing.py); joint PD
   (kp, kd from ``swing``) to q, dq targets, ``tau_ff = g_leg``.
6. Limits: tau_ff clipped to the torque limits, q targets to the joint ranges, dq targets to the
   joint speed limits. If anything came out non-finite (a NaN state or joint reading), the
   command is a joint hold of the measured pose with the swing gains instead ("safe_hold").

Sign conventions: f is the ground-reaction force on the foot in world axes; J = d(foot
position, world axes)/dq; the joints push the ground with -f, hence tau = -J' f.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from rtl_locomotion.gait import LATE, LOST, N_LEGS, TrotGait
from rtl_locomotion.joint_hold import JointTargets
from rtl_locomotion.kinematics import KinematicModel
from rtl_locomotion.locomotion_config import LocomotionConfig
from rtl_locomotion.model_accel import in_action_set, is_valid_action, model_accel
from rtl_locomotion.stance_lsq import StanceLSQ
from rtl_locomotion.stance_qp import StanceQP
from rtl_locomotion.state import RobotState, desired_state, rot_z, tracking_error
from rtl_locomotion.swing import GroundPlane, LegGeometry, SwingPlanner
from rtl_locomotion.wrench import StanceResult
from rtl_sim_bridge.go2_model import JOINT_NAMES, Go2Config


class LegController:
    """Trot controller below the action (see module docstring)."""

    def __init__(self, cfg: LocomotionConfig, robot_cfg: Go2Config) -> None:
        self.cfg = cfg
        self.robot_cfg = robot_cfg
        self.geom = LegGeometry.from_robot(robot_cfg)
        self.torque_limits = np.asarray(robot_cfg.torque_limits, dtype=float)
        self.speed_limits = np.asarray(robot_cfg.max_joint_speeds, dtype=float)
        self.kin = KinematicModel(robot_cfg, cfg.body.gravity)
        self.gait = TrotGait(cfg.gait)
        self.swing = SwingPlanner(cfg.swing, self.geom, self.speed_limits)
        self.ground = GroundPlane(self.geom.foot_radius, cfg.swing.ground_from_feet)
        self.qp = StanceQP(cfg.stance, cfg.body)
        self.lsq = StanceLSQ(cfg.stance, cfg.body)
        self.names = tuple(JOINT_NAMES)
        self.joint_damping = float(robot_cfg.joint.damping)
        self.joint_frictionloss = float(robot_cfg.joint.frictionloss)
        self.last_stance: StanceResult | None = None

    def reset(self) -> None:
        """A fresh start: gait clock, contact-state machine, swing plans (world-frame lift-off and
        touchdown points of the last run) and the stance QP's warm start."""
        self.gait.reset()
        self.ground = GroundPlane(self.geom.foot_radius, self.cfg.swing.ground_from_feet)
        self.swing = SwingPlanner(self.cfg.swing, self.geom, self.speed_limits)
        self.qp = StanceQP(self.cfg.stance, self.cfg.body)
        self.lsq = StanceLSQ(self.cfg.stance, self.cfg.body)
        self.last_stance = None

    # -- actions ------------------------------------------------------------------------
    def model_action(self, state: RobotState, vx_ref: float, wz_ref: float) -> np.ndarray:
        """Model acceleration (REFERENCE §5) for this state, clipped to A (6,)."""
        e = tracking_error(state.s, desired_state(vx_ref, wz_ref, self.cfg))
        return model_accel(e, self.cfg.model_accel, self.cfg.action_set)

    def check_action(self, action: Any) -> str:
        """Empty if the action may be executed, else the reason it may not."""
        if not is_valid_action(action):
            return "invalid (non-finite or not shape (6,))"
        if not in_action_set(action, self.cfg.action_set):
            return "outside the action set A"
        return ""

    def hold_targets(self, q: np.ndarray) -> JointTargets:
        """Joint hold of the measured pose (stand pose where q is not finite), swing gains."""
        q = np.where(np.isfinite(q), q, np.asarray(self.robot_cfg.stand_pose, dtype=float))
        n = len(self.names)
        return JointTargets(self.names, np.clip(q, self.geom.q_min, self.geom.q_max), np.zeros(n),
                            np.full(n, self.cfg.swing.kp), np.full(n, self.cfg.swing.kd), np.zeros(n))

    # -- the tick -------------------------------------------------------------------------
    def step(self, t: float, state: RobotState, q: np.ndarray, dq: np.ndarray, contacts: np.ndarray,
             action: Any, vx_ref: float, wz_ref: float) -> tuple[JointTargets, dict[str, Any]]:
        """One control tick at time t (s): joint targets and diagnostics.

        ``q``, ``dq`` (12,) measured joints (JOINT_NAMES order); ``contacts`` (4,) measured foot
        contacts (FR, FL, RR, RL); ``action`` (6,) desired [a_v, a_w] in the body frame.
        """
        cfg = self.cfg
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        reason = self.check_action(action)
        if reason:
            a = self.model_action(state, vx_ref, wz_ref)
            used = "model"
            if not is_valid_action(a):
                a, used = np.zeros(6), "zero"
        else:
            a = np.asarray(action, dtype=float).copy()
            used = "given"

        r_body = state.rotation
        r_head = rot_z(state.yaw)
        r_action = r_body if cfg.stance.action_frame == "body" else r_head

        kin = self.kin
        kin.update(state.quat_wxyz, q)
        gs = self.gait.update(t, contacts)

        # stance forces
        com = kin.com_offset if cfg.body.com_from_model else np.zeros(3)
        solver = self.qp if cfg.stance.solver == "qp" else self.lsq
        res = solver.solve(kin.foot_pos - com, a, gs.loaded, r_action, r_body)
        self.last_stance = res

        q_des = q.copy()
        dq_des = np.zeros(12)
        kp = np.zeros(12)
        kd = np.zeros(12)
        tau = np.zeros(12)
        base = np.asarray(state.position, dtype=float)
        v_w = np.asarray(state.v_world, dtype=float)
        w_w = r_body @ np.asarray(state.w_body, dtype=float)
        contacts = np.asarray(contacts, dtype=bool)
        feet_w = base + kin.foot_pos
        self.ground.update(feet_w, gs.loaded & contacts, base[2] - state.height)
        t_stance = self.gait.stance_duration
        t_swing = self.gait.swing_duration
        look_s = cfg.swing.lookahead * cfg.control_period
        for i in range(N_LEGS):
            sl = slice(3 * i, 3 * i + 3)
            if gs.loaded[i]:
                tau[sl] = -kin.foot_jac[i].T @ res.forces[i]
                if cfg.stance.gravity_compensation:
                    tau[sl] += kin.gravity_torques[sl]
                tau[sl] += (cfg.stance.joint_damping_compensation * self.joint_damping * dq[sl]
                            + cfg.stance.joint_friction_compensation * self.joint_frictionloss
                            * np.tanh(dq[sl] / cfg.stance.friction_velocity))
                kd[sl] = cfg.stance.kd
                if gs.mode[i] != LOST:
                    self.swing.end[i] = feet_w[i]      # reach reference if contact is lost
                    continue
                # loaded but in the air: also hold it near its last contact point, reaching down
                p_t, v_t = self.swing.target(i, 1.0, t_swing, True, float(gs.late_time[i]))
                q_des[sl], dq_des[sl] = self.swing.joint_targets(i, p_t, v_t, base, v_w, w_w, r_body)
                kp[sl] = cfg.swing.kp
                kd[sl] = cfg.swing.kd
                continue
            if gs.lift_off[i]:
                self.swing.lift_off(i, feet_w[i])
            late = gs.mode[i] == LATE
            if not late:
                time_left = (1.0 - float(gs.swing_progress[i])) * float(gs.swing_time[i])
                self.swing.foothold(i, base, r_body, state.yaw, v_w, float(w_w[2]), vx_ref, self.ground,
                                    time_left, t_stance)
            progress = min(1.0, float(gs.swing_progress[i]) + look_s / float(gs.swing_time[i]))
            p_t, v_t = self.swing.target(i, progress, float(gs.swing_time[i]), late, float(gs.late_time[i]))
            q_des[sl], dq_des[sl] = self.swing.joint_targets(i, p_t, v_t, base, v_w, w_w, r_body)
            kp[sl] = cfg.swing.kp
            kd[sl] = cfg.swing.kd
            if cfg.swing.gravity_compensation:
                tau[sl] = kin.gravity_torques[sl]

        q_des = np.clip(q_des, self.geom.q_min, self.geom.q_max)
        dq_des = np.clip(dq_des, -self.speed_limits, self.speed_limits)
        tau = np.clip(tau, -self.torque_limits, self.torque_limits)
        safe_hold = not all(np.all(np.isfinite(x)) for x in (q_des, dq_des, tau))
        if safe_hold:
            targets = self.hold_targets(q)
        else:
            targets = JointTargets(self.names, q_des, dq_des, kp, kd, tau)
        diag: dict[str, Any] = {
            "qp_status": res.status,
            "qp_fallback": res.fallback,
            "solve_time_s": res.solve_time,
            "a_desired": res.a_desired,
            "a_achieved": res.a_achieved,
            "stance_mask": gs.loaded.copy(),
            "scheduled_stance": gs.scheduled_stance.copy(),
            "gait_mode": gs.mode,
            "forces": res.forces,
            "action_used": used,
            "action_rejected": reason,
            "safe_hold": safe_hold,
        }
        return targets, diag
