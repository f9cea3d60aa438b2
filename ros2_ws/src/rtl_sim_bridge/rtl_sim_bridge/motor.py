"""Go2 motor model and motor-command validation (ROS-free).

Each of the 12 motors applies, at the physics rate (500 Hz),

    tau = kp (q_des - q) + kd (dq_des - dq) + tau_ff          (N m)

clamped to the torque limit with speed derating: torque that accelerates the joint further in
the direction it already turns falls linearly from the limit at rest to zero at the maximum joint
speed; braking torque keeps the full limit. An optional actuator delay (default 0, 10 ms in
REFERENCE.md §5) applies a command only after it has been held that long in sim time.
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from rtl_common.config import spec

NUM_JOINTS = 12


@dataclass
class MotorConfig:
    """Motor model parameters (sim seconds, N m s/rad)."""

    delay_s: float = spec(0.0, ge=0.0, le=0.1, doc="actuator delay, s of sim time (REFERENCE: 0.01)")
    command_timeout_s: float = spec(0.1, gt=0.0, le=10.0, doc="no valid command this long -> damping, s")
    damping_kd: float = spec(2.0, ge=0.0, le=20.0, doc="joint damping gain in damping mode, N m s/rad")
    max_kp: float = spec(500.0, gt=0.0, doc="largest accepted position gain, N m/rad")
    max_kd: float = spec(50.0, gt=0.0, doc="largest accepted velocity gain, N m s/rad")
    position_tolerance: float = spec(0.05, ge=0.0, le=0.5, doc="q_des may exceed the joint range by this, rad")


@dataclass(frozen=True)
class MotorLimits:
    """Per-joint limits, arrays of 12 in JOINT_NAMES order."""

    names: tuple[str, ...]
    q_min: np.ndarray
    q_max: np.ndarray
    torque: np.ndarray
    speed: np.ndarray


@dataclass
class MotorCommand:
    """Validated per-joint command (arrays of 12 in the limits' joint order), stamped in sim time."""

    q: np.ndarray
    dq: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    tau_ff: np.ndarray
    stamp: float = 0.0


def validate_command(names: list[str], q: list[float], dq: list[float], kp: list[float], kd: list[float],
                     tau_ff: list[float], limits: MotorLimits, cfg: MotorConfig,
                     stamp: float = 0.0) -> tuple[MotorCommand | None, str]:
    """Check a raw command; return (command in joint order, "") or (None, reason).

    Rejected: wrong or duplicate joint names, arrays of the wrong length, NaN/inf, negative or
    too-large gains, q_des outside the joint range, |dq_des| above the speed limit, |tau_ff| above
    the torque limit.
    """
    n = len(limits.names)
    if len(names) != n:
        return None, f"expected {n} joint names, got {len(names)}"
    if list(names) == list(limits.names):
        order = None                               # already in joint order (the usual case)
    else:
        if len(set(names)) != n:
            return None, "duplicate joint names"
        index = {name: i for i, name in enumerate(limits.names)}
        unknown = [name for name in names if name not in index]
        if unknown:
            return None, f"unknown joint name '{unknown[0]}'"
        order = np.array([index[name] for name in names])
    fields = {"q": q, "dq": dq, "kp": kp, "kd": kd, "tau_ff": tau_ff}
    arrays: dict[str, np.ndarray] = {}
    for key, values in fields.items():
        if len(values) != n:
            return None, f"'{key}' has {len(values)} values, expected {n}"
        arr = np.array(values, dtype=float)       # a copy: the command must not change with its source
        if not np.isfinite(arr).all():
            bad = names[int(np.flatnonzero(~np.isfinite(arr))[0])]
            return None, f"non-finite '{key}' for {bad}"
        if order is not None:
            out = np.empty(n)
            out[order] = arr
            arr = out
        arrays[key] = arr
    tol = cfg.position_tolerance
    checks = (   # (field, its out-of-range mask, the rule) -- masks built one at a time
        ("kp", lambda a: (a < 0) | (a > cfg.max_kp), f"outside [0, {cfg.max_kp}]"),
        ("kd", lambda a: (a < 0) | (a > cfg.max_kd), f"outside [0, {cfg.max_kd}]"),
        ("q", lambda a: (a < limits.q_min - tol) | (a > limits.q_max + tol), "outside the joint range"),
        ("dq", lambda a: np.abs(a) > limits.speed, "above the joint speed limit"),
        ("tau_ff", lambda a: np.abs(a) > limits.torque, "above the torque limit"),
    )
    for key, out_of_range, rule in checks:
        bad = out_of_range(arrays[key])
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            return None, f"'{key}' of {limits.names[j]} = {arrays[key][j]:.4g} {rule}"
    return MotorCommand(stamp=stamp, **arrays), ""


def clamp_torque(tau: np.ndarray, dq: np.ndarray, limits: MotorLimits) -> np.ndarray:
    """Clamp desired torques (N m) to the speed-derated limits at joint speeds ``dq`` (rad/s)."""
    # np.minimum / np.maximum instead of np.clip: the same values, a fraction of the call overhead
    # (this runs every physics step); 1 - |dq| / speed <= 1 needs no upper clip
    derate = np.maximum(1.0 - np.abs(dq) / limits.speed, 0.0)
    lim = np.where(tau * dq > 0.0, limits.torque * derate, limits.torque)
    return np.minimum(np.maximum(tau, -lim), lim)


class MotorModel:
    """Holds the active command (after delay) and computes joint torques every physics step."""

    def __init__(self, limits: MotorLimits, cfg: MotorConfig) -> None:
        self.limits, self.cfg = limits, cfg
        self._pending: collections.deque[tuple[float, MotorCommand]] = collections.deque()
        self.active: MotorCommand | None = None
        self.last_valid_time = -math.inf
        self.damping = True

    def reset(self) -> None:
        self._pending.clear()
        self.active = None
        self.last_valid_time = -math.inf
        self.damping = True

    def submit(self, cmd: MotorCommand, now: float) -> None:
        """Queue a validated command received at sim time ``now`` (s)."""
        self._pending.append((now + self.cfg.delay_s, cmd))
        self.last_valid_time = now

    def torques(self, q: np.ndarray, dq: np.ndarray, now: float) -> np.ndarray:
        """Joint torques (N m) at sim time ``now`` from measured q (rad) and dq (rad/s)."""
        while self._pending and self._pending[0][0] <= now + 1e-9:
            self.active = self._pending.popleft()[1]
        self.damping = self.active is None or now - self.last_valid_time > self.cfg.command_timeout_s
        if self.damping:
            tau = -self.cfg.damping_kd * dq
        else:
            c = self.active
            assert c is not None
            tau = c.kp * (c.q - q) + c.kd * (c.dq - dq) + c.tau_ff
        return clamp_torque(tau, dq, self.limits)
