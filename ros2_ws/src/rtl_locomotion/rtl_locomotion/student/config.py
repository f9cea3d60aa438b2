"""Parameters of the HP-Student (`config/student.yaml`), as typed dataclasses (ROS-free).

Every hyper-parameter of the observation/action normalisation, the reward, the DDPG/TD3 agent,
the replay buffer and the background learner lives here with bounds (REFERENCE §4 defaults);
the modules read them and hold no numbers of their own.
Units: observation ``[d_wp (m), psi_wp (rad), e (10, see teacher_model)]``; action
``[a_v (3) m/s^2, a_w (3) rad/s^2]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rtl_common.config import load_yaml, spec

CONFIG = Path(__file__).resolve().parent.parent / "config" / "student.yaml"

OBS_DIM = 12
ACTION_DIM = 6
STATE_DIM = 10

_P_DIAG = [140.6434, 134.7596, 134.7596, 49.641, 11.1111, 3.3058, 3.6008, 3.6394, 3.6394, 4.3232]
_P_COUPLE = {(0, 6): 5.3276, (1, 7): 6.6219, (2, 8): 6.622, (3, 9): 6.8662}


def reference_p() -> list[list[float]]:
    """The reference implementation's Lyapunov matrix P (REFERENCE §4): diagonal + symmetric couplings."""
    p = [[0.0] * STATE_DIM for _ in range(STATE_DIM)]
    for i, v in enumerate(_P_DIAG):
        p[i][i] = v
    for (i, j), v in _P_COUPLE.items():
        p[i][j] = p[j][i] = v
    return p


@dataclass
class ObservationConfig:
    """``o_n = clip(o / scale, -clip, clip)`` with ``o = [d_wp, psi_wp, e (10)]``.

    The e scales are the safety-set half-widths where S has a row (h 0.15 m, roll/pitch 0.35 rad,
    vx 0.4 m/s) and typical trotting magnitudes elsewhere, so that one unit is "at the edge of S".
    """

    d_wp_scale: float = spec(5.0, gt=0.0, le=100.0, doc="waypoint distance giving 1.0, m")
    psi_wp_scale: float = spec(math.pi, gt=0.0, le=10.0, doc="heading deviation giving 1.0, rad (pi: (-1, 1])")
    e_scale: list[float] = spec([0.15, 0.35, 0.35, 1.0, 0.4, 0.4, 0.4, 1.0, 1.0, 1.0], gt=0.0, le=100.0,
                                length=STATE_DIM,
                                doc="h m, roll/pitch/yaw rad, vx/vy/vz m/s, wx/wy/wz rad/s giving 1.0")
    clip: float = spec(5.0, gt=0.0, le=100.0, doc="normalised observations are clipped to [-clip, clip]")


@dataclass
class ActionConfig:
    """Action set A = {|a_v| <= max_lin, |a_w| <= max_ang} (REFERENCE §1); ``a = scale * u``, u in [-1, 1]^6."""

    max_lin: float = spec(10.0, gt=0.0, le=100.0, doc="m/s^2 (must match locomotion.yaml action_set)")
    max_ang: float = spec(20.0, gt=0.0, le=200.0, doc="rad/s^2 (must match locomotion.yaml action_set)")


@dataclass
class RewardConfig:
    """REFERENCE §4 reward; every weight is a magnitude >= 0, the sign of each term is fixed in reward.py."""

    lyapunov: float = spec(100.0, ge=0.0, le=1e6, doc="x (e'Pe - e1'Pe1): positive when e'Pe decreases")
    progress: float = spec(50.0, ge=0.0, le=1e6, doc="x (d_prev - d), 1/m: positive when getting closer")
    waypoint: float = spec(100.0, ge=0.0, le=1e6, doc="x exp(-waypoint_decay * T_reach) when a waypoint is reached")
    waypoint_decay: float = spec(0.0, ge=0.0, lt=1.0, doc="lambda of the paper's r_wp (0: constant bonus)")
    goal: float = spec(500.0, ge=0.0, le=1e6, doc="bonus when the goal is reached")
    collision: float = spec(100.0, ge=0.0, le=1e6, doc="penalty (x -1) on a body collision")
    fall: float = spec(10000.0, ge=0.0, le=1e7, doc="penalty (x -1) on a fall")
    energy: float = spec(0.05, ge=0.0, le=1e3, doc="x -p_motor, 1/W")
    copper_loss: float = spec(1.3, ge=0.0, le=100.0, doc="L_copper in p = sum max(tau qd + L tau^2, 0), W/(N m)^2")
    track_lin_vel: float = spec(5.0, ge=0.0, le=1e4, doc="x exp(-|e_v|^2 / track_sigma2)")
    track_ang_vel: float = spec(5.0, ge=0.0, le=1e4, doc="x exp(-|e_w|^2 / track_sigma2)")
    track_sigma2: float = spec(0.2, gt=0.0, le=100.0, doc="tracking kernel width, (m/s)^2 or (rad/s)^2")
    lin_vel_index: list[int] = spec([4, 5, 6], ge=0, le=STATE_DIM - 1, doc="indices of e forming e_v")
    ang_vel_index: list[int] = spec([7, 8, 9], ge=0, le=STATE_DIM - 1, doc="indices of e forming e_w")
    orientation: float = spec(80.0, ge=0.0, le=1e5, doc="x -|e_rpy|^2, 1/rad^2")
    height: float = spec(50.0, ge=0.0, le=1e5, doc="x -|e_h|, 1/m")
    P: list[list[float]] = spec(default_factory=reference_p, doc="10x10 symmetric Lyapunov matrix")

    def validate(self) -> None:
        if len(self.P) != STATE_DIM or any(len(row) != STATE_DIM for row in self.P):
            raise ValueError(f"P must be {STATE_DIM}x{STATE_DIM}")
        for i in range(STATE_DIM):
            for j in range(i + 1, STATE_DIM):
                if abs(self.P[i][j] - self.P[j][i]) > 1e-9:
                    raise ValueError(f"P must be symmetric (P[{i}][{j}] != P[{j}][{i}])")


@dataclass
class TD3Config:
    """TD3 extras (Fujimoto et al. 2018); used when ``agent.algorithm == td3``. Noise in the unit action space."""

    target_noise: float = spec(0.2, ge=0.0, le=1.0, doc="std of the target-policy smoothing noise")
    target_noise_clip: float = spec(0.5, ge=0.0, le=1.0, doc="clip of that noise")
    policy_delay: int = spec(2, ge=1, le=100, doc="critic updates per actor/target update")


@dataclass
class AgentConfig:
    """Actor-critic (REFERENCE §4: the reference's DDPG; TD3 optional)."""

    algorithm: str = spec("ddpg", choices=("ddpg", "td3"))
    actor_hidden: list[int] = spec([512, 256, 128], ge=1, le=8192, doc="actor hidden widths (12 -> ... -> 6, tanh)")
    critic_hidden: list[int] = spec([512, 256, 128], ge=1, le=8192, doc="critic hidden widths (12+6 -> ... -> 1)")
    activation: str = spec("elu", choices=("elu", "relu", "tanh"))
    final_init: float = spec(3e-3, ge=0.0, le=1.0,
                             doc="output layers start uniform in +-final_init (actions start near 0); 0: torch default")
    actor_lr: float = spec(1e-3, gt=0.0, le=1.0)
    critic_lr: float = spec(1e-3, gt=0.0, le=1.0)
    gamma: float = spec(0.99, ge=0.0, lt=1.0, doc="discount")
    polyak: float = spec(0.995, ge=0.0, le=1.0, doc="target <- polyak target + (1 - polyak) online")
    batch_size: int = spec(256, ge=1, le=65536, doc="transitions per update")
    exploration_std: float = spec(0.02, ge=0.0, le=1.0, doc="Gaussian exploration in the unit action space")
    grad_clip: float = spec(0.0, ge=0.0, le=1e6, doc="max gradient norm per network (0: off)")
    actor_delay_updates: int = spec(0, ge=0, le=10_000_000,
                                    doc="critic-only updates before the actor learns (a warm-up that keeps a "
                                        "prior policy from being pulled by an untrained critic)")
    prior_weight: float = spec(0.0, ge=0.0, le=1e6,
                               doc="actor loss = -Q / mean|Q| + prior_weight * mean (u - u_prior)^2 with "
                                   "u_prior the physics model's action (student/prior.py); 0: plain DDPG/TD3")
    trust_region: float = spec(0.0, ge=0.0, le=2.0,
                               doc="unit actions: the actor's output is clipped, per component, to within this "
                                   "of the physics prior clip(M o_n, -1, 1) (0: off)")
    td3: TD3Config = field(default_factory=TD3Config)
    seed: int = spec(0, ge=0, le=2**31 - 1, doc="weights, exploration, target noise, sampling")
    torch_threads: int = spec(1, ge=0, le=64, doc="torch.set_num_threads (0: leave torch's default)")

    def validate(self) -> None:
        if not self.actor_hidden or not self.critic_hidden:
            raise ValueError("actor_hidden and critic_hidden need at least one layer")


@dataclass
class BufferConfig:
    """Replay buffer (REFERENCE §4: 1e5), shared by student and teacher transitions."""

    capacity: int = spec(100_000, ge=1, le=100_000_000)
    teacher_fraction: float | None = spec(None, ge=0.0, le=1.0,
                                          doc="share of teacher tuples per batch (null: uniform over all)")


@dataclass
class LearnerConfig:
    """Background learning worker."""

    mode: str = spec("thread", choices=("thread", "inline"),
                     doc="thread: updates in a worker thread; inline: due updates run in notify_steps (deterministic)")
    update_ratio: float = spec(1.0, ge=0.0, le=1000.0, doc="updates per environment/robot step")
    learning_starts: int = spec(1000, ge=1, le=10_000_000, doc="buffer size before the first update")
    sync_every: int = spec(10, ge=1, le=1_000_000, doc="updates between actor copies to the acting policy")
    max_backlog: float = spec(100.0, gt=0.0, le=1e9,
                              doc="owed updates beyond this are dropped (counted) when learning falls behind")
    frozen: bool = spec(False, doc="start frozen (no learning: evaluation)")
    idle_sleep_s: float = spec(0.002, gt=0.0, le=1.0, doc="worker wait when no update is due, s")
    worker_nice: int = spec(10, ge=0, le=19,
                            doc="OS nice of the worker thread (Linux): the acting thread wins a contended core")


@dataclass
class StudentConfig:
    """All of `config/student.yaml`."""

    observation: ObservationConfig = field(default_factory=ObservationConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    buffer: BufferConfig = field(default_factory=BufferConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)


def load_student_config(path: str | Path = CONFIG, overrides: dict[str, Any] | None = None) -> StudentConfig:
    """Load and validate the student parameters (``overrides``: nested dict merged over the file)."""
    return load_yaml(StudentConfig, path, overrides)


def config_path(value: str) -> Path:
    """A student YAML path, or a profile name: '' / 'default' = student.yaml, NAME = student_NAME.yaml."""
    if not value or value == "default":
        return CONFIG
    if value.endswith((".yaml", ".yml")) or "/" in value:
        return Path(value)
    return CONFIG.parent / f"student_{value}.yaml"
