"""Single-rigid-body wrench model shared by the stance-force solvers (ROS-free).

Conventions (stance_qp.py has the full statement):

- ``f`` (4, 3): ground-reaction forces on the feet, world axes, N (``tau = -J' f`` realises them).
- ``r`` (4, 3): foot positions relative to the robot's CoM, world axes, m.
- ``A f`` (6): net force and net moment about the CoM, world axes.
- Accelerations ``a = [a_v, a_w]`` are read in the action frame (rotation ``r_action`` to world).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtl_locomotion.locomotion_config import BodyConfig

N_FEET = 4
N_VAR = 12


@dataclass
class StanceResult:
    """Output of one force distribution."""

    forces: np.ndarray          # (4, 3) ground-reaction forces, world frame, N
    status: str                 # solver status ("solved", "no_stance", "lsq", ...)
    solve_time: float           # wall time of update + solve (s)
    a_desired: np.ndarray       # (6,) the acceleration asked for (action frame)
    a_achieved: np.ndarray      # (6,) the acceleration A f realises (action frame)
    wrench_desired: np.ndarray  # (6,) b, world
    wrench_achieved: np.ndarray  # (6,) A f, world
    fallback: bool = False      # True if the QP failed and the closed form was used
    iterations: int = 0         # OSQP iterations (0 for the closed form)
    projection: float = 0.0     # largest change by the exact projection onto the constraints, N


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x such that [v]x u = v x u."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def wrench_matrix(r: np.ndarray) -> np.ndarray:
    """A (6, 12) mapping stacked foot forces to net force and moment about the CoM.

    Column 3 i + k is foot i's force component k; the moment rows are [r_i]x per foot.
    """
    r = np.asarray(r, dtype=float).reshape(N_FEET, 3)
    a = np.zeros((6, N_VAR))
    a[0, 0::3] = a[1, 1::3] = a[2, 2::3] = 1.0
    a[3, 1::3], a[3, 2::3] = -r[:, 2], r[:, 1]
    a[4, 0::3], a[4, 2::3] = r[:, 2], -r[:, 0]
    a[5, 0::3], a[5, 1::3] = -r[:, 1], r[:, 0]
    return a


class RigidBody:
    """Single-rigid-body mapping between accelerations and CoM wrenches."""

    def __init__(self, body: BodyConfig) -> None:
        self.mass = body.mass
        self.gravity = body.gravity
        self.inertia = np.asarray(body.inertia, dtype=float).reshape(3, 3)
        self._gvec = np.array([0.0, 0.0, body.gravity])

    def desired_wrench(self, a: np.ndarray, r_action: np.ndarray, r_body: np.ndarray) -> np.ndarray:
        """b (6,) world, for action a (6,) read in the frame ``r_action`` (-> world)."""
        i_w = r_body @ self.inertia @ r_body.T
        lin = self.mass * (r_action @ a[:3] + self._gvec)
        ang = i_w @ (r_action @ a[3:])
        return np.concatenate((lin, ang))

    def accel_from_wrench(self, w: np.ndarray, r_action: np.ndarray, r_body: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`desired_wrench`: the acceleration (action frame) a wrench realises."""
        i_w = r_body @ self.inertia @ r_body.T
        a_v = r_action.T @ (w[:3] / self.mass - self._gvec)
        a_w = r_action.T @ np.linalg.solve(i_w, w[3:])
        return np.concatenate((a_v, a_w))


def project_forces(f: np.ndarray, loaded: np.ndarray, mu: float, fz_min: float, fz_max: float) -> np.ndarray:
    """Exact projection-by-clipping onto the constraint set (returns a new (4, 3) array)."""
    f = np.array(f, dtype=float).reshape(N_FEET, 3)
    f[:, 2] = np.clip(f[:, 2], fz_min, fz_max)
    lim = mu * f[:, 2]
    f[:, 0] = np.clip(f[:, 0], -lim, lim)
    f[:, 1] = np.clip(f[:, 1], -lim, lim)
    f[~np.asarray(loaded, dtype=bool)] = 0.0
    return f
