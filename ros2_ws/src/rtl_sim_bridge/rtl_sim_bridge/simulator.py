"""The simulated Go2 in its world (ROS-free): physics, motor model, sensors, pushes.

Frames: world = `odom` (z up, start at the origin facing +x); base = `base_link`.
Everything here runs in sim time; nothing reads the wall clock. The ROS bridge and the
in-process loop both drive this one class.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from rtl_common.geometry import quat_to_rpy
from rtl_sim_bridge.depth_camera import DepthCamera
from rtl_sim_bridge.go2_model import FOOT_GEOMS, JOINT_NAMES, LEG_NAMES, Go2Config, load_robot_config
from rtl_sim_bridge.motor import MotorCommand, MotorLimits, MotorModel, validate_command
from rtl_sim_bridge.sim_config import SimConfig
from rtl_sim_bridge.world import World, WorldConfig, generate_world, load_world_config


@dataclass
class ImuReading:
    """IMU sample in the `imu_link` frame (aligned with the base)."""

    stamp: float
    quat_wxyz: np.ndarray  # orientation estimate of imu_link in the world frame
    gyro: np.ndarray  # rad/s
    acc: np.ndarray  # m/s^2, specific force (reads +9.81 up at rest)


@dataclass
class GroundTruth:
    """Privileged base state: for tests and metrics only, never for control."""

    stamp: float
    pos: np.ndarray  # m, world
    quat_wxyz: np.ndarray
    lin_vel_world: np.ndarray  # m/s
    ang_vel_body: np.ndarray  # rad/s
    height: float  # base height above the ground under it, m


def _as_index(idx: list[int]) -> slice | np.ndarray:
    """A slice for consecutive indices (numpy returns views, cheaply), else an index array."""
    arr = np.asarray(idx, dtype=int)
    if arr.size and np.array_equal(arr, np.arange(arr[0], arr[0] + arr.size)):
        return slice(int(arr[0]), int(arr[0]) + arr.size)
    return arr


class Simulator:
    """MuJoCo Go2 + world, stepped at the model's timestep (2 ms)."""

    def __init__(self, cfg: SimConfig, world_cfg: WorldConfig | None = None,
                 robot_cfg: Go2Config | None = None) -> None:
        self.cfg = cfg
        self.robot_cfg = robot_cfg or load_robot_config()
        self.world_cfg = world_cfg or load_world_config(cfg.world)
        self.rejected_commands = 0
        self.last_reject_reason = ""
        self._build(cfg.seed)

    # -- construction ----------------------------------------------------------------------
    def _build(self, seed: int) -> None:
        self.seed = seed
        self.world: World = generate_world(self.world_cfg, seed, robot=self.robot_cfg)
        self.model = mujoco.MjModel.from_xml_string(self.world.mjcf)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = float(m.opt.timestep)
        self.steps_per_tick = self._steps_for(self.cfg.rates.control_hz)
        jids = [m.joint(name).id for name in JOINT_NAMES]
        # index arrays, as slices where contiguous (views: the per-step path copies nothing)
        self._qadr = _as_index([m.jnt_qposadr[j] for j in jids])
        self._vadr = _as_index([m.jnt_dofadr[j] for j in jids])
        self._act = _as_index([m.actuator(name).id for name in JOINT_NAMES])
        self._base = m.body("base").id
        acc, gyro, quat = (int(m.sensor(name).adr[0]) for name in ("imu_acc", "imu_gyro", "imu_quat"))
        self._imu_adr = _as_index([*range(acc, acc + 3), *range(gyro, gyro + 3)])   # [acc, gyro], summed per step
        self._quat_adr = slice(quat, quat + 4)
        self._foot_geoms = np.array([m.geom(name).id for name in FOOT_GEOMS])
        self._robot_bodies = self._subtree(self._base)
        obstacle_names = {o.name for o in self.world.obstacles}
        self._obstacle_geoms = {g for g in range(m.ngeom) if m.geom(g).name in obstacle_names}
        rc = self.robot_cfg
        self.limits = MotorLimits(
            names=tuple(JOINT_NAMES),
            q_min=np.array([m.jnt_range[j][0] for j in jids]),
            q_max=np.array([m.jnt_range[j][1] for j in jids]),
            torque=np.array(rc.torque_limits, dtype=float),
            speed=np.array(rc.max_joint_speeds, dtype=float),
        )
        self.motor = MotorModel(self.limits, self.cfg.motor)
        self.camera = DepthCamera(m, self.cfg.camera, seed=seed) if self.cfg.camera_enabled else None
        self.reset_state()

    def _steps_for(self, rate_hz: float) -> int:
        steps = 1.0 / (rate_hz * self.dt)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ValueError(f"rate {rate_hz} Hz does not divide the physics rate {1 / self.dt:.0f} Hz")
        return int(round(steps))

    def _subtree(self, root: int) -> set[int]:
        out = {root}
        for b in range(self.model.nbody):
            p = b
            while p > 0:
                if p == root:
                    out.add(b)
                    break
                p = self.model.body_parentid[p]
        return out

    def reset(self, seed: int | None = None) -> None:
        """Back to the start pose; with a new ``seed``, regenerate the world first."""
        if seed is not None and seed != self.seed:
            self._build(seed)
        else:
            self.reset_state()

    def reset_state(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        x, y, z, yaw = self.world.start_pose
        self.data.qpos[0:3] = (x, y, z)
        self.data.qpos[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.data.qpos[self._qadr] = self.robot_cfg.stand_pose
        mujoco.mj_forward(self.model, self.data)
        self.motor.reset()
        self.physics_steps = 0
        self._imu_sum = np.zeros(6)  # accelerometer and gyro summed since the last IMU sample
        self._imu_n = 0
        rng = np.random.default_rng([self.seed, 1])
        self._noise = np.random.default_rng([self.seed, 2])
        n = self.cfg.imu
        self._gyro_bias = rng.normal(0.0, n.gyro_bias_std, 3)
        self._acc_bias = rng.normal(0.0, n.acc_bias_std, 3)

    # -- commands --------------------------------------------------------------------------
    def submit_command(self, names: list[str], q, dq, kp, kd, tau_ff, stamp: float | None = None) -> str:
        """Validate and queue a motor command; returns "" if accepted, else the reason (counted)."""
        cmd, reason = validate_command(list(names), q, dq, kp, kd, tau_ff, self.limits, self.cfg.motor,
                                       stamp=self.time if stamp is None else stamp)
        if cmd is None:
            self.rejected_commands += 1
            self.last_reject_reason = reason
            return reason
        self.motor.submit(cmd, self.time)
        return ""

    def submit(self, cmd: MotorCommand) -> None:
        """Queue an already validated command (the in-process loop's path)."""
        self.motor.submit(cmd, self.time)

    # -- stepping --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps: motor torques, scheduled pushes, integration."""
        d, m = self.data, self.model
        pushes = self.cfg.pushes and bool(self.world.pushes)
        for _ in range(n):
            d.ctrl[self._act] = self.motor.torques(d.qpos[self._qadr], d.qvel[self._vadr], d.time)
            if pushes:
                d.xfrc_applied[self._base, :3] = self._push_force(d.time)
            mujoco.mj_step(m, d)
            self.physics_steps += 1
            self._imu_sum += d.sensordata[self._imu_adr]
            self._imu_n += 1

    def _push_force(self, t: float) -> np.ndarray:
        """The world's scheduled push on the base at sim time ``t`` (world, N); zero with ``pushes: false``."""
        if not self.cfg.pushes:
            return np.zeros(3)
        for push in self.world.pushes:
            if push.time_s <= t < push.time_s + push.duration_s:
                return np.asarray(push.force_n, dtype=float)
        return np.zeros(3)

    @property
    def damping(self) -> bool:
        return self.motor.damping

    # -- sensors ---------------------------------------------------------------------------
    def joint_velocity_torque(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocities (rad/s) and applied torques (N m), JOINT_NAMES order, as read-only views
        of the physics state (no copies: valid until the next step)."""
        d = self.data
        dq, tau = d.qvel[self._vadr], d.ctrl[self._act]
        dq.flags.writeable = tau.flags.writeable = False
        return dq, tau

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions (rad), velocities (rad/s), applied torques (N m), JOINT_NAMES order."""
        d = self.data
        return d.qpos[self._qadr].copy(), d.qvel[self._vadr].copy(), d.ctrl[self._act].copy()

    def imu(self) -> ImuReading:
        """Noisy IMU sample: specific force and rate averaged over the physics steps since the last
        sample (the anti-aliasing of a real IMU), plus seeded white noise and a per-episode bias."""
        d, n, rng = self.data, self.cfg.imu, self._noise
        if self._imu_n:
            mean = self._imu_sum / self._imu_n
        else:
            mean = d.sensordata[self._imu_adr].copy()
        self._imu_sum[:] = 0.0
        self._imu_n = 0
        gyro = mean[3:] + self._gyro_bias + rng.normal(0.0, n.gyro_noise_std, 3)
        acc = mean[:3] + self._acc_bias + rng.normal(0.0, n.acc_noise_std, 3)
        quat = d.sensordata[self._quat_adr].copy()
        if n.orientation_noise_std > 0:
            dq = np.concatenate(([1.0], 0.5 * rng.normal(0.0, n.orientation_noise_std, 3)))
            res = np.empty(4)
            mujoco.mju_mulQuat(res, quat, dq)
            quat = res / np.linalg.norm(res)
        return ImuReading(self.time, quat, gyro, acc)

    def foot_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Per foot (FR, FL, RR, RL): contact flag and total normal force (N)."""
        force = np.zeros(len(LEG_NAMES))
        wrench = np.zeros(6)
        d = self.data
        for i in range(d.ncon):
            con = d.contact[i]
            for k, g in enumerate(self._foot_geoms):
                if con.geom1 == g or con.geom2 == g:
                    mujoco.mj_contactForce(self.model, d, i, wrench)
                    force[k] += abs(wrench[0])
        return force > self.cfg.contact_force_threshold_n, force

    def foot_wrench(self) -> np.ndarray:
        """Privileged (diagnostics): the ground's contact forces on the feet, summed (6,), world frame: the
        force (N) and its moment (N m) about the robot's centre of mass (legs included). What the stance
        forces really deliver, to compare with the stance QP's wrench."""
        d, m = self.data, self.model
        com = d.subtree_com[self._base]
        out = np.zeros(6)
        wrench = np.zeros(6)
        feet = set(self._foot_geoms.tolist())
        for i in range(d.ncon):
            con = d.contact[i]
            if con.geom1 not in feet and con.geom2 not in feet:
                continue
            mujoco.mj_contactForce(m, d, i, wrench)
            force = con.frame.reshape(3, 3).T @ wrench[:3]     # on geom2, from geom1, world frame
            if con.geom1 in feet:
                force = -force
            out[:3] += force
            out[3:] += np.cross(con.pos - com, force)
        return out

    def ground_truth(self) -> GroundTruth:
        d = self.data
        pos = d.qpos[0:3].copy()
        quat = d.qpos[3:7].copy()
        vel = d.qvel[0:3].copy()  # free joint: world-frame linear velocity
        ang = d.qvel[3:6].copy()  # free joint: body-frame angular velocity
        return GroundTruth(self.time, pos, quat, vel, ang, float(pos[2] - self.world.ground_height(pos[0], pos[1])))

    def camera_points(self) -> np.ndarray:
        """Depth points (N, 3) float32 in the camera optical frame (x right, y down, z forward)."""
        if self.camera is None:
            return np.zeros((0, 3), np.float32)
        return self.camera.capture(self.data)

    def fallen(self) -> bool:
        gt = self.ground_truth()
        roll, pitch, _ = quat_to_rpy(gt.quat_wxyz)
        return gt.height < self.cfg.fall_height_m or max(abs(roll), abs(pitch)) > self.cfg.fall_tilt_rad

    def body_collisions(self, min_force_n: float = 1.0) -> list[str]:
        """Obstacles (rocks, trees, stones) touched by a non-foot robot geom with > ``min_force_n`` N."""
        d, m = self.data, self.model
        hits, wrench = [], np.zeros(6)
        feet = set(self._foot_geoms.tolist())
        for i in range(d.ncon):
            con = d.contact[i]
            for robot_geom, other in ((con.geom1, con.geom2), (con.geom2, con.geom1)):
                if (other in self._obstacle_geoms and robot_geom not in feet
                        and m.geom_bodyid[robot_geom] in self._robot_bodies):
                    mujoco.mj_contactForce(m, d, i, wrench)
                    if abs(wrench[0]) > min_force_n:
                        hits.append(m.geom(other).name)
        return hits
