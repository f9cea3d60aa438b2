"""Parameters of the walking layer (`config/locomotion.yaml`), as typed dataclasses (ROS-free).

Every tunable of gait, swing, stance force distribution, model acceleration and the action set
lives here with bounds; the modules read them, they hold no numbers of their own.
Units: m, s, kg, N, N m, rad, Hz.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rtl_common.config import load_yaml, spec

CONFIG = Path(__file__).with_name("config") / "locomotion.yaml"

_V3 = dict(length=3)
_V4 = dict(length=4)
_V6 = dict(length=6)


@dataclass
class BodyConfig:
    """Single-rigid-body model used by the force distribution (REFERENCE §5)."""

    mass: float = spec(15.0, gt=0.0, le=100.0, doc="total robot mass, kg")
    inertia: list[float] = spec([0.1585, 0.0001, -0.0155, 0.0001, 0.4686, 0.0, -0.0155, 0.0, 0.5245],
                                ge=-10.0, le=10.0, length=9, doc="row-major 3x3 body-frame inertia, kg m^2")
    gravity: float = spec(9.81, gt=0.0, le=20.0, doc="m/s^2")
    com_from_model: bool = spec(True, doc="CoM offset from the kinematic copy (else the base origin)")

    def validate(self) -> None:
        i = self.inertia
        if any(abs(i[a] - i[b]) > 1e-12 for a, b in ((1, 3), (2, 6), (5, 7))):
            raise ValueError("inertia must be symmetric")


@dataclass
class DesiredStateConfig:
    """Desired state s_d (REFERENCE §1): h from here, vx and wz from the planner."""

    height: float = spec(0.30, gt=0.1, le=0.5, doc="desired base height above the ground, m")


@dataclass
class ModelAccelConfig:
    """PD model acceleration of REFERENCE §5 (a_lin from height and velocity, a_ang from attitude)."""

    kp_pos: list[float] = spec([0.0, 0.0, 50.0], ge=0.0, le=1000.0, **_V3, doc="1/s^2 (only z acts: height)")
    kd_vel: list[float] = spec([10.0, 10.0, 10.0], ge=0.0, le=1000.0, **_V3, doc="1/s")
    kp_rpy: list[float] = spec([50.0, 50.0, 0.0], ge=0.0, le=1000.0, **_V3, doc="1/s^2 (yaw not regulated)")
    kd_omega: list[float] = spec([10.0, 10.0, 10.0], ge=0.0, le=1000.0, **_V3, doc="1/s")


@dataclass
class ActionSetConfig:
    """Action set A = {|a_v| <= max_lin, |a_w| <= max_ang}, elementwise (REFERENCE §1)."""

    max_lin: float = spec(10.0, gt=0.0, le=100.0, doc="m/s^2")
    max_ang: float = spec(20.0, gt=0.0, le=200.0, doc="rad/s^2")


@dataclass
class GaitConfig:
    """Periodic trot with contact-state correction (see gait.py for the rule)."""

    frequency: float = spec(2.0, gt=0.1, le=10.0, doc="gait cycles per second, Hz")
    duty: float = spec(0.5, gt=0.05, lt=0.95, doc="stance fraction of a cycle")
    phase_offsets: list[float] = spec([0.0, 0.5, 0.5, 0.0], ge=0.0, lt=1.0, **_V4, doc="FR, FL, RR, RL")
    early_touchdown_progress: float = spec(0.55, ge=0.0, le=1.0,
                                           doc="swing fraction after which a measured contact ends the swing")
    liftoff_min_support: int = spec(2, ge=0, le=3,
                                    doc="delay a lift-off while fewer other feet support (0: never delay)")
    liftoff_max_delay: float = spec(0.3, ge=0.0, lt=1.0, doc="longest lift-off delay, fraction of the swing")
    late_touchdown: bool = spec(True, doc="a stance foot without contact is unloaded and keeps reaching down")


@dataclass
class SwingConfig:
    """Raibert footholds, swing trajectory and swing-leg joint PD."""

    apex_height: float = spec(0.08, ge=0.0, le=0.25, doc="foot lift above the straight start-end line, m")
    xy_fraction: float = spec(0.8, gt=0.1, le=1.0, doc="swing progress at which xy reaches the foothold")
    raibert_gain: float = spec(1.0, ge=0.0, le=3.0, doc="scales v T_stance / 2")
    velocity_feedback: float = spec(0.03, ge=0.0, le=0.5, doc="k in + k (v - v_d), s")
    clip_x: float = spec(0.15, gt=0.0, le=0.5, doc="|foothold - hip| limit along x (heading frame), m")
    clip_y: float = spec(0.08, gt=0.0, le=0.5, doc="|foothold - hip| limit along y (heading frame), m")
    foot_offset_y: float = spec(0.0, ge=-0.1, le=0.1, doc="outward shift of the nominal foothold, m")
    ground_from_feet: bool = spec(True, doc="foothold z from a plane through the feet's contact points (else base z - h)")
    touchdown_depth: float = spec(0.01, ge=0.0, le=0.1, doc="target below the estimated ground at touchdown, m")
    late_reach_speed: float = spec(0.3, ge=0.0, le=2.0, doc="late touchdown: reach down at this speed, m/s")
    late_reach_max: float = spec(0.06, ge=0.0, le=0.2, doc="late touchdown: at most this far below plan, m")
    lookahead: float = spec(0.5, ge=0.0, le=2.0, doc="PD target at t + lookahead * control period")
    kp: float = spec(30.0, ge=0.0, le=500.0, doc="swing joint stiffness, N m/rad")
    kd: float = spec(1.0, ge=0.0, le=50.0, doc="swing joint damping, N m s/rad")
    gravity_compensation: bool = spec(True, doc="add leg gravity torques to swing legs")
    min_leg_length: float = spec(0.12, gt=0.0, le=0.5, doc="IK clamps the hip-foot distance to at least this, m")
    max_leg_length_ratio: float = spec(0.995, gt=0.5, le=1.0, doc="IK clamps at this fraction of full reach")
    jacobian_damping: float = spec(1e-4, ge=0.0, le=1.0, doc="damped least squares for dq = J^-1 v, m^2")


@dataclass
class StanceConfig:
    """Stance-force distribution (QP and the closed-form alternative) and stance-leg torques."""

    solver: str = spec("qp", choices=("qp", "lsq"), doc="qp: OSQP; lsq: weighted least squares + clipping")
    action_frame: str = spec("body", choices=("body", "heading"),
                             doc="frame in which the action's accelerations are read")
    mu: float = spec(0.7, gt=0.0, le=2.0, doc="friction coefficient of the pyramid")
    fz_min: float = spec(10.0, ge=0.0, le=200.0, doc="N, loaded stance foot")
    fz_max: float = spec(130.0, gt=0.0, le=500.0, doc="N")
    wrench_weights: list[float] = spec([1.0, 1.0, 1.0, 50.0, 50.0, 50.0], gt=0.0, le=1e4, **_V6,
                                       doc="diagonal of W in ||W (A f - b)||^2 (fx fy fz tx ty tz)")
    regularization: float = spec(1e-2, ge=0.0, le=10.0, doc="reg in + reg ||f||^2, 1/N^2 scale")
    kd: float = spec(0.0, ge=0.0, le=10.0, doc="joint damping on stance legs, N m s/rad")
    gravity_compensation: bool = spec(True, doc="add leg gravity torques to stance legs")
    joint_damping_compensation: float = spec(1.0, ge=0.0, le=1.0,
                                             doc="stance legs: add this share of the joint damping torque (d dq)")
    joint_friction_compensation: float = spec(1.0, ge=0.0, le=1.0,
                                              doc="stance legs: add this share of the joint friction loss")
    friction_velocity: float = spec(0.2, gt=0.0, le=10.0, doc="friction compensation = loss tanh(dq / this), rad/s")
    # OSQP settings
    eps_abs: float = spec(1e-4, gt=0.0, le=1.0)
    eps_rel: float = spec(1e-4, gt=0.0, le=1.0)
    max_iter: int = spec(400, ge=10, le=100000)
    rho: float = spec(0.1, gt=0.0, le=1e6)
    polish: bool = spec(False)

    def validate(self) -> None:
        if self.fz_min >= self.fz_max:
            raise ValueError("fz_min must be < fz_max")


@dataclass
class LocomotionConfig:
    """Walking layer: everything below the action."""

    control_period: float = spec(0.02, gt=0.0, le=0.1, doc="s (50 Hz)")
    body: BodyConfig = field(default_factory=BodyConfig)
    desired: DesiredStateConfig = field(default_factory=DesiredStateConfig)
    model_accel: ModelAccelConfig = field(default_factory=ModelAccelConfig)
    action_set: ActionSetConfig = field(default_factory=ActionSetConfig)
    gait: GaitConfig = field(default_factory=GaitConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    stance: StanceConfig = field(default_factory=StanceConfig)


def load_locomotion_config(path: str | Path | None = None, overrides: dict | None = None) -> LocomotionConfig:
    """Load the walking parameters (default: the package's `config/locomotion.yaml`)."""
    return load_yaml(LocomotionConfig, path or CONFIG, overrides)
