"""Unitree Go2 as MJCF, generated from the figures in ``config/go2.yaml`` (no ROS imports).

Frames: the trunk body ``base`` is REP-103 (x forward, y left, z up), origin at the trunk origin;
the four hip joints lie in its z = 0 plane. All units SI (m, kg, kg m^2, rad, N m).

Model layout (names are a contract with the simulator, controller and ray-cast camera):

- free joint ``floating_base`` on body ``base``; legs in order ``LEG_NAMES`` = FR, FL, RR, RL;
  bodies ``<leg>_hip``, ``<leg>_thigh``, ``<leg>_calf``; hinge joints ``<leg>_{hip,thigh,calf}_joint``
  (axes x, y, y); the qpos order is base (7) then ``JOINT_NAMES`` (12).
- ``<motor>`` actuators named like their joints, gear 1, ctrl = joint torque (N m), limited to
  the torque limits of ``go2.yaml``.
- foot spheres ``<leg>_foot`` (geoms in the calf bodies) and sites ``<leg>_foot_site`` at their
  centres; site ``imu`` (axes = trunk axes) with sensors ``imu_acc`` (accelerometer, m/s^2),
  ``imu_gyro`` (rad/s) and ``imu_quat`` (framequat of the imu site = base orientation, w x y z).
- site and camera ``depth_camera`` on the trunk front: MuJoCo camera convention, i.e. the view
  direction is the frame's **-z** axis, **+y** is image up and **+x** image right. It looks
  forward (base +x), pitched down by ``depth_camera.pitch_down``. (A ROS optical frame, z forward,
  x right, y down, is this frame rotated by 180 deg about its x axis.)
- collision: every robot geom is in geom group ``ROBOT_GEOM_GROUP`` (1) with
  contype/conaffinity ``ROBOT_CONTYPE``/``ROBOT_CONAFFINITY`` (2/1); world geoms use
  ``WORLD_CONTYPE``/``WORLD_CONAFFINITY`` (1/3). MuJoCo collides two geoms when
  ``(ct1 & ca2) or (ct2 & ca1)``: robot-robot 2&1 = 0 (no self collision), robot-world 2&3 != 0,
  world-world 1&3 != 0 (stones hit terrain and each other).
- feet have ``priority`` ``FOOT_PRIORITY`` (1), so their friction, condim and stiff solref are used
  against ordinary world geoms (equal priorities would average solref and take the max
  friction); low-friction world geoms (ice) must use a higher priority to win.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from rtl_common.config import load_yaml, spec

CONFIG_DIR = Path(__file__).resolve().parent / "config"

LEG_NAMES: tuple[str, ...] = ("FR", "FL", "RR", "RL")
JOINT_KINDS: tuple[str, ...] = ("hip", "thigh", "calf")
JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{k}_joint" for leg in LEG_NAMES for k in JOINT_KINDS)
FOOT_GEOMS: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEG_NAMES)
FOOT_SITES: tuple[str, ...] = tuple(f"{leg}_foot_site" for leg in LEG_NAMES)

ROBOT_GEOM_GROUP = 1
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3
FOOT_PRIORITY = 1

_V3 = dict(length=3)
_RANGE = dict(ge=-2 * math.pi, le=2 * math.pi, length=2)


# ----------------------------------------------------------------------------- configuration
@dataclass
class TrunkConfig:
    mass: float = spec(gt=0.0, le=100.0, doc="kg")
    com: list[float] = spec(ge=-1.0, le=1.0, **_V3, doc="CoM in the trunk frame, m")
    principal_inertia: list[float] = spec(gt=0.0, le=10.0, **_V3, doc="kg m^2")
    inertia_quat: list[float] = spec(ge=-1.0, le=1.0, length=4, doc="principal axes (w x y z)")
    box_half_size: list[float] = spec(gt=0.0, le=1.0, **_V3, doc="collision box, m")
    imu_pos: list[float] = spec(ge=-1.0, le=1.0, **_V3, doc="IMU site, trunk frame, m")


@dataclass
class CameraConfig:
    pos: list[float] = spec(ge=-1.0, le=1.0, **_V3, doc="trunk frame, m")
    pitch_down: float = spec(ge=-1.5, le=1.5, doc="rad below horizontal")
    fovy: float = spec(gt=1.0, lt=179.0, doc="vertical field of view, deg")


@dataclass
class HipConfig:
    offset: list[float] = spec(ge=-1.0, le=1.0, **_V3, doc="front-left hip joint, trunk frame, m")
    mass: float = spec(gt=0.0, le=10.0, doc="kg")
    inertia: list[float] = spec(gt=0.0, le=1.0, **_V3, doc="diagonal, kg m^2")
    com: list[float] = spec(ge=-0.5, le=0.5, **_V3, doc="front-left hip frame, m")
    range: list[float] = spec(**_RANGE, doc="rad")
    cylinder_radius: float = spec(gt=0.0, le=0.2, doc="m")
    cylinder_span: list[float] = spec(ge=0.0, le=0.3, length=2, doc="outward extent, m")


@dataclass
class ThighConfig:
    offset: float = spec(ge=0.0, le=0.5, doc="outward from the hip joint, m")
    length: float = spec(gt=0.0, le=1.0, doc="m")
    mass: float = spec(gt=0.0, le=10.0, doc="kg")
    inertia: list[float] = spec(gt=0.0, le=1.0, **_V3, doc="diagonal, kg m^2")
    com: list[float] = spec(ge=-0.5, le=0.5, **_V3, doc="left thigh frame, m")
    range_front: list[float] = spec(**_RANGE, doc="rad")
    range_rear: list[float] = spec(**_RANGE, doc="rad")
    capsule_radius: float = spec(gt=0.0, le=0.2, doc="m")
    capsule_span: list[float] = spec(ge=0.0, le=1.0, length=2, doc="depth below the joint, m")


@dataclass
class CalfConfig:
    length: float = spec(gt=0.0, le=1.0, doc="calf joint to foot centre, m")
    mass: float = spec(gt=0.0, le=10.0, doc="kg, incl. foot")
    inertia: list[float] = spec(gt=0.0, le=1.0, **_V3, doc="diagonal, kg m^2")
    com: list[float] = spec(ge=-0.5, le=0.5, **_V3, doc="left calf frame, m")
    range: list[float] = spec(**_RANGE, doc="rad")
    capsule_radius: float = spec(gt=0.0, le=0.2, doc="m")
    capsule_span: list[float] = spec(ge=0.0, le=1.0, length=2, doc="depth below the joint, m")


@dataclass
class FootConfig:
    radius: float = spec(gt=0.0, le=0.2, doc="m")
    friction: float = spec(ge=0.0, le=5.0, doc="sliding friction coefficient")
    condim: int = spec(choices=(1, 3, 4, 6))
    solref: list[float] = spec(gt=0.0, le=10.0, length=2, doc="(time constant s, damping ratio)")


@dataclass
class JointConfig:
    damping: float = spec(ge=0.0, le=10.0, doc="N m s/rad")
    armature: float = spec(ge=0.0, le=1.0, doc="kg m^2")
    frictionloss: float = spec(ge=0.0, le=10.0, doc="N m")


@dataclass
class MotorConfig:
    torque_limit: list[float] = spec(gt=0.0, le=200.0, **_V3, doc="(hip, thigh, calf), N m")
    max_speed: list[float] = spec(gt=0.0, le=200.0, **_V3, doc="(hip, thigh, calf), rad/s")


@dataclass
class PoseConfig:
    home: list[float] = spec(ge=-5.0, le=5.0, **_V3, doc="(hip, thigh, calf) per leg, rad")
    stand: list[float] = spec(ge=-5.0, le=5.0, **_V3, doc="(hip, thigh, calf) per leg, rad")


@dataclass
class SimConfig:
    timestep: float = spec(ge=1e-4, le=0.02, doc="s")
    integrator: str = spec(choices=("Euler", "implicitfast", "implicit", "RK4"))


@dataclass
class Go2Config:
    """All Go2 figures (see ``config/go2.yaml`` for units and provenance)."""

    trunk: TrunkConfig
    depth_camera: CameraConfig
    hip: HipConfig
    thigh: ThighConfig
    calf: CalfConfig
    foot: FootConfig
    joint: JointConfig
    motor: MotorConfig
    poses: PoseConfig
    sim: SimConfig

    def validate(self) -> None:
        for name, (lo, hi) in (("hip.range", self.hip.range), ("thigh.range_front", self.thigh.range_front),
                               ("thigh.range_rear", self.thigh.range_rear), ("calf.range", self.calf.range)):
            if lo >= hi:
                raise ValueError(f"{name}: must be [low, high] with low < high (got [{lo}, {hi}])")

    @property
    def home_pose(self) -> list[float]:
        """Crouched home pose, 12 joint angles in ``JOINT_NAMES`` order, rad."""
        return list(self.poses.home) * len(LEG_NAMES)

    @property
    def stand_pose(self) -> list[float]:
        """Standing target, 12 joint angles in ``JOINT_NAMES`` order, rad."""
        return list(self.poses.stand) * len(LEG_NAMES)

    @property
    def torque_limits(self) -> np.ndarray:
        """Per-joint torque limits in ``JOINT_NAMES`` order, N m (12,)."""
        return np.tile(self.motor.torque_limit, len(LEG_NAMES))

    @property
    def max_joint_speeds(self) -> np.ndarray:
        """Per-joint speed limits in ``JOINT_NAMES`` order, rad/s (12,)."""
        return np.tile(self.motor.max_speed, len(LEG_NAMES))

    @property
    def total_mass(self) -> float:
        """Trunk plus four legs, kg."""
        leg = self.hip.mass + self.thigh.mass + self.calf.mass
        return self.trunk.mass + len(LEG_NAMES) * leg


def load_robot_config(path: str | Path | None = None) -> Go2Config:
    """Load the Go2 figures (default: the package's ``config/go2.yaml``)."""
    path = Path(path) if path is not None else CONFIG_DIR / "go2.yaml"
    return load_yaml(Go2Config, path)


# ----------------------------------------------------------------------------- kinematics
def leg_signs(leg: str) -> tuple[int, int]:
    """(sx, sy): +1/-1 for front/rear and left/right."""
    return (1 if leg[0] == "F" else -1), (1 if leg[1] == "L" else -1)


def foot_position(cfg: Go2Config, leg: str, q: Sequence[float]) -> np.ndarray:
    """Foot-sphere centre in the trunk frame (m) for leg joint angles q = (hip, thigh, calf), rad."""
    sx, sy = leg_signs(leg)

    def rx(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    hx, hy, hz = cfg.hip.offset
    calf = np.array([0.0, 0.0, -cfg.calf.length])
    knee = np.array([0.0, 0.0, -cfg.thigh.length]) + ry(q[2]) @ calf
    thigh = np.array([0.0, sy * cfg.thigh.offset, 0.0]) + ry(q[1]) @ knee
    return np.array([sx * hx, sy * hy, hz]) + rx(q[0]) @ thigh


def standing_height(cfg: Go2Config, leg_pose: Sequence[float]) -> float:
    """Trunk-origin height (m) above flat ground with all legs at leg_pose and a level trunk."""
    lowest = min(foot_position(cfg, leg, leg_pose)[2] for leg in LEG_NAMES)
    return -lowest + cfg.foot.radius


def robot_qpos(cfg: Go2Config, joints: Sequence[float], x: float = 0.0, y: float = 0.0,
               z: float | None = None, yaw: float = 0.0) -> np.ndarray:
    """Robot qpos (19,): base position (m, world), base quat (w x y z, yaw about z), 12 joints (rad).

    ``z`` defaults to the standing height of the first leg's pose on flat ground at z = 0.
    """
    joints = np.asarray(joints, dtype=float)
    if z is None:
        z = standing_height(cfg, joints[:3])
    quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    return np.concatenate([[x, y, z], quat, joints])


def stand_qpos(cfg: Go2Config, x: float = 0.0, y: float = 0.0, z: float | None = None,
               yaw: float = 0.0) -> np.ndarray:
    """Robot qpos (19,) at the stand pose (see :func:`robot_qpos`)."""
    return robot_qpos(cfg, cfg.stand_pose, x, y, z, yaw)


# ----------------------------------------------------------------------------- MJCF
def fmt(*values: float) -> str:
    """Deterministic, compact number formatting for MJCF (no '-0')."""
    return " ".join(f"{float(v) + 0.0:.6g}" for v in values)


_ROBOT_GEOM = (f'group="{ROBOT_GEOM_GROUP}" contype="{ROBOT_CONTYPE}" '
               f'conaffinity="{ROBOT_CONAFFINITY}"')


def _camera_xyaxes(pitch_down: float) -> str:
    """xyaxes of a frame looking along trunk +x (its -z), pitched down, +y up, +x = trunk -y."""
    return fmt(0.0, -1.0, 0.0, math.sin(pitch_down), 0.0, math.cos(pitch_down))


def _leg_xml(cfg: Go2Config, leg: str, indent: str) -> str:
    sx, sy = leg_signs(leg)
    hip, thigh, calf, foot, jd = cfg.hip, cfg.thigh, cfg.calf, cfg.foot, cfg.joint
    dyn = f'damping="{fmt(jd.damping)}" armature="{fmt(jd.armature)}" frictionloss="{fmt(jd.frictionloss)}"'
    thigh_range = thigh.range_front if sx > 0 else thigh.range_rear
    hx, hy, hz = hip.offset
    c0, c1 = hip.cylinder_span
    t0, t1 = thigh.capsule_span
    k0, k1 = calf.capsule_span
    i = indent
    lines = [
        f'{i}<body name="{leg}_hip" pos="{fmt(sx * hx, sy * hy, hz)}">',
        f'{i}  <inertial pos="{fmt(sx * hip.com[0], sy * hip.com[1], hip.com[2])}" mass="{fmt(hip.mass)}" '
        f'diaginertia="{fmt(*hip.inertia)}"/>',
        f'{i}  <joint name="{leg}_hip_joint" axis="1 0 0" range="{fmt(*hip.range)}" {dyn}/>',
        f'{i}  <geom name="{leg}_hip_cylinder" type="cylinder" size="{fmt(hip.cylinder_radius)}" '
        f'fromto="{fmt(0, sy * c0, 0, 0, sy * c1, 0)}" {_ROBOT_GEOM} rgba="0.2 0.2 0.2 1"/>',
        f'{i}  <body name="{leg}_thigh" pos="{fmt(0, sy * thigh.offset, 0)}">',
        f'{i}    <inertial pos="{fmt(thigh.com[0], sy * thigh.com[1], thigh.com[2])}" mass="{fmt(thigh.mass)}" '
        f'diaginertia="{fmt(*thigh.inertia)}"/>',
        f'{i}    <joint name="{leg}_thigh_joint" axis="0 1 0" range="{fmt(*thigh_range)}" {dyn}/>',
        f'{i}    <geom name="{leg}_thigh_capsule" type="capsule" size="{fmt(thigh.capsule_radius)}" '
        f'fromto="{fmt(0, 0, -t0, 0, 0, -t1)}" {_ROBOT_GEOM} rgba="0.7 0.7 0.7 1"/>',
        f'{i}    <body name="{leg}_calf" pos="{fmt(0, 0, -thigh.length)}">',
        f'{i}      <inertial pos="{fmt(calf.com[0], sy * calf.com[1], calf.com[2])}" mass="{fmt(calf.mass)}" '
        f'diaginertia="{fmt(*calf.inertia)}"/>',
        f'{i}      <joint name="{leg}_calf_joint" axis="0 1 0" range="{fmt(*calf.range)}" {dyn}/>',
        f'{i}      <geom name="{leg}_calf_capsule" type="capsule" size="{fmt(calf.capsule_radius)}" '
        f'fromto="{fmt(0, 0, -k0, 0, 0, -k1)}" {_ROBOT_GEOM} rgba="0.2 0.2 0.2 1"/>',
        f'{i}      <geom name="{leg}_foot" type="sphere" size="{fmt(foot.radius)}" pos="{fmt(0, 0, -calf.length)}" '
        f'{_ROBOT_GEOM} priority="{FOOT_PRIORITY}" condim="{foot.condim}" friction="{fmt(foot.friction)} 0.005 0.0001" '
        f'solref="{fmt(*foot.solref)}" rgba="0.1 0.1 0.1 1"/>',
        f'{i}      <site name="{leg}_foot_site" pos="{fmt(0, 0, -calf.length)}" size="0.005"/>',
        f'{i}    </body>',
        f'{i}  </body>',
        f'{i}</body>',
    ]
    return "\n".join(lines)


def robot_body_xml(cfg: Go2Config, pos: Sequence[float] | None = None, yaw: float = 0.0,
                   indent: str = "    ") -> str:
    """The ``<body name="base">`` subtree (goes in ``<worldbody>``).

    ``pos`` (m, world) and ``yaw`` (rad) set qpos0 of the free joint; by default the robot stands
    on straight legs (hinge qpos0 = 0) with its feet at z = 0.
    """
    if pos is None:
        pos = (0.0, 0.0, standing_height(cfg, (0.0, 0.0, 0.0)))
    t, cam, i = cfg.trunk, cfg.depth_camera, indent
    quat = fmt(math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
    xyaxes = _camera_xyaxes(cam.pitch_down)
    lines = [
        f'{i}<body name="base" pos="{fmt(*pos)}" quat="{quat}" sleep="never">',
        f'{i}  <freejoint name="floating_base"/>',
        f'{i}  <inertial pos="{fmt(*t.com)}" quat="{fmt(*t.inertia_quat)}" mass="{fmt(t.mass)}" '
        f'diaginertia="{fmt(*t.principal_inertia)}"/>',
        f'{i}  <geom name="base_box" type="box" size="{fmt(*t.box_half_size)}" {_ROBOT_GEOM} rgba="0.8 0.8 0.8 1"/>',
        f'{i}  <site name="imu" pos="{fmt(*t.imu_pos)}" size="0.01"/>',
        f'{i}  <site name="depth_camera" pos="{fmt(*cam.pos)}" xyaxes="{xyaxes}" size="0.01"/>',
        f'{i}  <camera name="depth_camera" pos="{fmt(*cam.pos)}" xyaxes="{xyaxes}" fovy="{fmt(cam.fovy)}"/>',
    ]
    lines += [_leg_xml(cfg, leg, i + "  ") for leg in LEG_NAMES]
    lines.append(f"{i}</body>")
    return "\n".join(lines)


def robot_actuator_xml(cfg: Go2Config, indent: str = "    ") -> str:
    """``<motor>`` lines (go in ``<actuator>``): ctrl = joint torque, N m, clipped to the limits."""
    lines = []
    for name, limit in zip(JOINT_NAMES, cfg.torque_limits):
        lines.append(f'{indent}<motor name="{name}" joint="{name}" gear="1" ctrllimited="true" '
                     f'ctrlrange="{fmt(-limit, limit)}"/>')
    return "\n".join(lines)


def robot_sensor_xml(cfg: Go2Config, indent: str = "    ") -> str:
    """IMU sensor lines (go in ``<sensor>``): imu_acc (m/s^2), imu_gyro (rad/s), imu_quat (w x y z)."""
    del cfg  # the layout is fixed; kept for a uniform signature
    return "\n".join([
        f'{indent}<accelerometer name="imu_acc" site="imu"/>',
        f'{indent}<gyro name="imu_gyro" site="imu"/>',
        f'{indent}<framequat name="imu_quat" objtype="site" objname="imu"/>',
    ])


def option_xml(cfg: Go2Config, sleep_tolerance: float | None = None) -> str:
    """``<compiler>`` and ``<option>`` lines shared by every model built here.

    With ``sleep_tolerance`` (MuJoCo's sleep velocity tolerance) body sleeping is enabled; the
    robot itself never sleeps.
    """
    option = f'timestep="{fmt(cfg.sim.timestep)}" integrator="{cfg.sim.integrator}"'
    if sleep_tolerance is None:
        return f'  <compiler angle="radian" autolimits="true"/>\n  <option {option}/>'
    return (f'  <compiler angle="radian" autolimits="true"/>\n'
            f'  <option {option} sleep_tolerance="{fmt(sleep_tolerance)}"><flag sleep="enable"/></option>')


def key_xml(name: str, qpos: Sequence[float], indent: str = "    ") -> str:
    """A ``<key>`` line with full-precision qpos."""
    values = " ".join(f"{float(v) + 0.0:.9g}" for v in qpos)
    return f'{indent}<key name="{name}" qpos="{values}"/>'


def robot_only_mjcf(cfg: Go2Config) -> str:
    """Complete model: the robot on a plane (z = 0), with keyframes ``home`` and ``stand``."""
    return "\n".join([
        '<mujoco model="go2">',
        option_xml(cfg),
        "  <worldbody>",
        '    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>',
        f'    <geom name="floor" type="plane" size="0 0 0.05" group="0" contype="{WORLD_CONTYPE}" '
        f'conaffinity="{WORLD_CONAFFINITY}" rgba="0.5 0.6 0.5 1"/>',
        robot_body_xml(cfg),
        "  </worldbody>",
        "  <actuator>", robot_actuator_xml(cfg), "  </actuator>",
        "  <sensor>", robot_sensor_xml(cfg), "  </sensor>",
        "  <keyframe>",
        key_xml("home", robot_qpos(cfg, cfg.home_pose)),
        key_xml("stand", stand_qpos(cfg)),
        "  </keyframe>",
        "</mujoco>",
        "",
    ])
