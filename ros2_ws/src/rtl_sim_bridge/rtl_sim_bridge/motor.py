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
    out = np.array(tau, dtype=float)
    n = out.shape
    _clamp_in_place(out, np.asarray(dq, dtype=float), limits, np.empty(n), np.empty(n), np.empty(n, dtype=bool))
    return out


def _clamp_in_place(tau: np.ndarray, dq: np.ndarray, limits: MotorLimits, w1: np.ndarray, w2: np.ndarray,
                    mask: np.ndarray) -> None:
    """:func:`clamp_torque` on ``tau`` in place, with work arrays ``w1``, ``w2`` (float) and ``mask`` (bool)
    of its shape: every physics step runs this, so it allocates nothing. The limit is the torque limit,
    derated by ``max(1 - |dq| / speed, 0)`` where ``tau`` drives the joint on in the way it turns
    (``tau dq > 0``); 1 - |dq| / speed <= 1 needs no upper clip."""
    np.abs(dq, out=w1)
    np.divide(w1, limits.speed, out=w1)
    np.subtract(1.0, w1, out=w1)
    np.maximum(w1, 0.0, out=w1)
    np.multiply(limits.torque, w1, out=w1)          # the derated limit
    np.multiply(tau, dq, out=w2)
    np.greater(w2, 0.0, out=mask)
    np.copyto(w2, limits.torque)
    np.copyto(w2, w1, where=mask)                   # the limit that applies to each joint
    np.negative(w2, out=w1)
    np.maximum(tau, w1, out=tau)
    np.minimum(tau, w2, out=tau)


class MotorModel:
    """Holds the active command (after delay) and computes joint torques every physics step."""

    def __init__(self, limits: MotorLimits, cfg: MotorConfig) -> None:
        self.limits, self.cfg = limits, cfg
        self._pending: collections.deque[tuple[float, MotorCommand]] = collections.deque()
        self.active: MotorCommand | None = None
        self.last_valid_time = -math.inf
        self.damping = True
        n = len(limits.names)
        self._w1, self._w2, self._mask = np.empty(n), np.empty(n), np.empty(n, dtype=bool)   # work arrays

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
        return self.torques_into(np.empty(len(self.limits.names)), q, dq, now)

    def torques_into(self, out: np.ndarray, q: np.ndarray, dq: np.ndarray, now: float) -> np.ndarray:
        """:meth:`torques` written into ``out`` (12,), which is returned; allocates nothing (the
        simulator's per-step path). ``out`` must not share memory with ``q`` or ``dq``."""
        while self._pending and self._pending[0][0] <= now + 1e-9:
            self.active = self._pending.popleft()[1]
        self.damping = self.active is None or now - self.last_valid_time > self.cfg.command_timeout_s
        w1, w2 = self._w1, self._w2
        if self.damping:
            np.multiply(-self.cfg.damping_kd, dq, out=out)
        else:
            c = self.active
            assert c is not None
            # kp (q_des - q) + kd (dq_des - dq) + tau_ff, summed in that order
            np.subtract(c.q, q, out=w1)
            np.multiply(c.kp, w1, out=w1)
            np.subtract(c.dq, dq, out=w2)
            np.multiply(c.kd, w2, out=w2)
            np.add(w1, w2, out=out)
            np.add(out, c.tau_ff, out=out)
        _clamp_in_place(out, dq, self.limits, w1, w2, self._mask)
        return out
