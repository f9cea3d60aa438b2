"""Parameters of the simulator and its bridge (`config/bridge.yaml`), as typed dataclasses."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rtl_common.config import load_yaml, spec
from rtl_sim_bridge.depth_camera import DepthCameraConfig
from rtl_sim_bridge.motor import MotorConfig

CONFIG_DIR = Path(__file__).with_name("config")


@dataclass
class ImuNoiseConfig:
    """IMU noise: white noise per sample plus a constant bias drawn per episode (seeded)."""

    gyro_noise_std: float = spec(0.005, ge=0.0, le=1.0, doc="rad/s")
    gyro_bias_std: float = spec(0.001, ge=0.0, le=1.0, doc="rad/s")
    acc_noise_std: float = spec(0.05, ge=0.0, le=10.0, doc="m/s^2")
    acc_bias_std: float = spec(0.02, ge=0.0, le=10.0, doc="m/s^2")
    orientation_noise_std: float = spec(0.002, ge=0.0, le=0.5, doc="rad, per axis of the orientation estimate")


@dataclass
class RatesConfig:
    """Publication rates, Hz. Each must divide the physics rate (500 Hz) into whole steps."""

    control_hz: float = spec(50.0, ge=1.0, le=500.0, doc="control tick: /clock, lockstep period")
    imu_hz: float = spec(100.0, ge=1.0, le=500.0)
    joint_states_hz: float = spec(50.0, ge=1.0, le=500.0)
    foot_contacts_hz: float = spec(50.0, ge=1.0, le=500.0)
    ground_truth_hz: float = spec(50.0, ge=1.0, le=500.0)
    status_hz: float = spec(10.0, ge=0.1, le=100.0)


@dataclass
class SimConfig:
    """Simulator bridge parameters."""

    world: str = spec("wild", doc="world name in config/worlds or a path to a world YAML")
    seed: int = spec(0, ge=0, le=2**31 - 1)
    mode: str = spec("realtime", choices=("realtime", "lockstep"))
    start_paused: bool = spec(False, doc="start paused (resume with the /sim/pause service)")
    lockstep_timeout_s: float = spec(1.0, gt=0.0, le=60.0,
                                     doc="lockstep: wall seconds to wait for a command before advancing anyway")
    contact_force_threshold_n: float = spec(5.0, ge=0.0, le=200.0, doc="foot in contact above this normal force, N")
    fall_height_m: float = spec(0.15, ge=0.0, le=0.5, doc="base below this height above ground = fall")
    fall_tilt_rad: float = spec(1.0, gt=0.0, le=3.2, doc="|roll| or |pitch| above this = fall")
    rates: RatesConfig = field(default_factory=RatesConfig)
    imu: ImuNoiseConfig = field(default_factory=ImuNoiseConfig)
    motor: MotorConfig = field(default_factory=MotorConfig)
    camera: DepthCameraConfig = field(default_factory=DepthCameraConfig)
    camera_enabled: bool = spec(True)
    pushes: bool = spec(True, doc="apply the world's push schedule (false: none, as in the paper's experiments)")


def load_sim_config(path: str | Path | None = None, overrides: dict | None = None) -> SimConfig:
    """Load the bridge YAML (default: the package's `config/bridge.yaml`) with optional overrides."""
    return load_yaml(SimConfig, path or CONFIG_DIR / "bridge.yaml", overrides)
