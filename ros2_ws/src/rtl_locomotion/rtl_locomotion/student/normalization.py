"""Observation and action normalisation of the HP-Student (REFERENCE §1, §4), ROS-free, numpy only.

Observation ``o = [d_wp, psi_wp, e (10)]`` (12): distance to the next waypoint (m), heading deviation to it
(rad, wrapped to (-pi, pi]) and the tracking error ``e = s - s_d``. The agent sees
``o_n = clip(o / scale, -clip, clip)`` with the scales of ``config/student.yaml`` (``observation``):
d_wp / 5 m, psi_wp / pi, and e by the safety-set half-widths (h 0.15 m, roll/pitch 0.35 rad, vx 0.4 m/s;
yaw 1 (always 0), vy, vz 0.4 m/s, w 1 rad/s).

Actions: the actor works in ``u in [-1, 1]^6``; the physical action is ``a = scale * u`` with
``scale = [max_lin] * 3 + [max_ang] * 3`` so ``u`` spans exactly the action set A. Learning, exploration
and the replay buffer all use ``u``; ``to_physical`` / ``to_unit`` convert at the boundary only.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rtl_locomotion.student.config import ACTION_DIM, OBS_DIM, STATE_DIM, ActionConfig, ObservationConfig, StudentConfig

I_D_WP, I_PSI_WP = 0, 1
E_SLICE = slice(2, 2 + STATE_DIM)
OBS_NAMES = ("d_wp", "psi_wp", "e_h", "e_roll", "e_pitch", "e_yaw", "e_vx", "e_vy", "e_vz", "e_wx", "e_wy", "e_wz")


def wrap_angle(x: float | np.ndarray) -> float | np.ndarray:
    """Wrap to (-pi, pi] (pi stays pi, -pi becomes pi)."""
    y = np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)
    return float(y) if np.ndim(y) == 0 else y


def build_observation(d_wp: float, psi_wp: float, e: np.ndarray) -> np.ndarray:
    """The physical observation ``[d_wp, wrap(psi_wp), e]`` (12,)."""
    e = np.asarray(e, dtype=float).reshape(-1)
    if e.shape != (STATE_DIM,):
        raise ValueError(f"e must have {STATE_DIM} entries (got {e.shape[0]})")
    o = np.empty(OBS_DIM)
    o[I_D_WP] = d_wp
    o[I_PSI_WP] = wrap_angle(psi_wp)
    o[E_SLICE] = e
    return o


def waypoint_observation(pose: tuple[float, float, float] | None, goal: tuple[float, float] | None,
                         e: np.ndarray) -> np.ndarray:
    """``[d_wp, psi_wp, e]`` from the robot's ``pose`` (x, y, yaw; m, rad) and the current waypoint
    ``goal`` (x, y; m), both in the odom frame; d_wp = psi_wp = 0 while either is unknown."""
    if pose is None or goal is None:
        return build_observation(0.0, 0.0, e)
    dx, dy = goal[0] - pose[0], goal[1] - pose[1]
    return build_observation(float(np.hypot(dx, dy)), float(wrap_angle(np.arctan2(dy, dx) - pose[2])), e)


@dataclass(frozen=True)
class ObservationNormalizer:
    """``o_n = clip(o / scale, -clip, clip)`` (psi_wp wrapped first)."""

    scale: np.ndarray   # (12,)
    clip: float

    @classmethod
    def from_config(cls, cfg: ObservationConfig) -> "ObservationNormalizer":
        scale = np.array([cfg.d_wp_scale, cfg.psi_wp_scale, *cfg.e_scale], dtype=float)
        return cls(scale=scale, clip=float(cfg.clip))

    def normalize(self, o: np.ndarray) -> np.ndarray:
        """(12,) or (N, 12) physical observation -> float32 normalised observation."""
        o = np.array(o, dtype=float)
        if o.shape[-1] != OBS_DIM:
            raise ValueError(f"observation must have {OBS_DIM} entries (got {o.shape[-1]})")
        o[..., I_PSI_WP] = wrap_angle(o[..., I_PSI_WP])
        return np.clip(o / self.scale, -self.clip, self.clip).astype(np.float32)

    def observe(self, d_wp: float, psi_wp: float, e: np.ndarray) -> np.ndarray:
        """Normalised observation straight from its parts."""
        return self.normalize(build_observation(d_wp, psi_wp, e))

    def denormalize(self, o_n: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`normalize` inside the clip range (for logs and plots)."""
        return np.asarray(o_n, dtype=float) * self.scale


@dataclass(frozen=True)
class ActionNormalizer:
    """``a = scale * u``, ``u in [-1, 1]^6``; ``scale = [max_lin]*3 + [max_ang]*3``."""

    scale: np.ndarray   # (6,)

    @classmethod
    def from_config(cls, cfg: ActionConfig) -> "ActionNormalizer":
        return cls(scale=np.array([cfg.max_lin] * 3 + [cfg.max_ang] * 3, dtype=float))

    def to_physical(self, u: np.ndarray) -> np.ndarray:
        """Unit action(s) -> physical action(s) in A (u is clipped to [-1, 1] first)."""
        u = np.asarray(u, dtype=float)
        if u.shape[-1] != ACTION_DIM:
            raise ValueError(f"action must have {ACTION_DIM} entries (got {u.shape[-1]})")
        return np.clip(u, -1.0, 1.0) * self.scale

    def to_unit(self, a: np.ndarray, clip: bool = True) -> np.ndarray:
        """Physical action(s) -> unit action(s); clipped to [-1, 1] (i.e. projected onto A) unless ``clip=False``."""
        a = np.asarray(a, dtype=float)
        if a.shape[-1] != ACTION_DIM:
            raise ValueError(f"action must have {ACTION_DIM} entries (got {a.shape[-1]})")
        u = a / self.scale
        return np.clip(u, -1.0, 1.0) if clip else u

    def in_action_set(self, a: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether physical action ``a`` lies in A."""
        return bool(np.all(np.abs(np.asarray(a, dtype=float)) <= self.scale + tol))


@dataclass(frozen=True)
class Normalization:
    """Both normalisers; stored in checkpoints so a policy is never run with other units than it learned."""

    obs: ObservationNormalizer
    action: ActionNormalizer

    @classmethod
    def from_config(cls, cfg: StudentConfig) -> "Normalization":
        return cls(ObservationNormalizer.from_config(cfg.observation), ActionNormalizer.from_config(cfg.action))

    def to_dict(self) -> dict[str, Any]:
        return {"obs_scale": [float(x) for x in self.obs.scale], "obs_clip": float(self.obs.clip),
                "action_scale": [float(x) for x in self.action.scale]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Normalization":
        return cls(ObservationNormalizer(np.asarray(d["obs_scale"], dtype=float), float(d["obs_clip"])),
                   ActionNormalizer(np.asarray(d["action_scale"], dtype=float)))

    def mismatch(self, other: "Normalization", rtol: float = 1e-9) -> str | None:
        """A one-line description of the first difference to ``other``, or None when they agree."""
        a, b = self.to_dict(), other.to_dict()
        for key in a:
            x, y = np.atleast_1d(a[key]), np.atleast_1d(b[key])
            if x.shape != y.shape or not np.allclose(x, y, rtol=rtol, atol=0.0):
                return f"{key}: {b[key]} != {a[key]}"
        return None


__all__ = ["ObservationNormalizer", "ActionNormalizer", "Normalization", "build_observation", "wrap_angle",
           "OBS_NAMES"]
