"""Closed-form stance-force alternative (the paper reference's approach), ROS-free.

Weighted, regularised least squares over the loaded feet only,

    f_s = (A_s' S A_s + reg I)^-1 A_s' S b,      S = W' W = diag(wrench_weights^2)

followed by clipping: fz into [fz_min, fz_max], then fx, fy into the friction pyramid
|fx|, |fy| <= mu fz; unloaded feet get zero. Same conventions as stance_qp.py. Cheaper than the
QP but the clipped forces no longer minimise the objective (it ignores the constraints while
solving), which is why the QP is the default.
"""
from __future__ import annotations

import time

import numpy as np

from rtl_locomotion.locomotion_config import BodyConfig, StanceConfig
from rtl_locomotion.wrench import N_FEET, RigidBody, StanceResult, project_forces, wrench_matrix


def lsq_forces(amat: np.ndarray, b: np.ndarray, weights_sq: np.ndarray, reg: float, loaded: np.ndarray,
               cfg: StanceConfig, mu: float | None = None) -> np.ndarray:
    """Clipped weighted least-squares forces (4, 3) for wrench matrix amat (6, 12) and target b (6,).

    ``mu`` defaults to ``cfg.mu``.
    """
    loaded = np.asarray(loaded, dtype=bool)
    f = np.zeros(3 * N_FEET)
    if loaded.any():
        cols = np.repeat(loaded, 3)
        a_s = amat[:, cols]
        aw = a_s * weights_sq[:, None]
        hess = a_s.T @ aw
        hess[np.diag_indices(hess.shape[0])] += reg
        f[cols] = np.linalg.solve(hess, aw.T @ b)
    return project_forces(f, loaded, cfg.mu if mu is None else mu, cfg.fz_min, cfg.fz_max)


class StanceLSQ:
    """Same interface as :class:`rtl_locomotion.stance_qp.StanceQP`, closed form + clipping."""

    def __init__(self, cfg: StanceConfig, body: BodyConfig) -> None:
        self.cfg = cfg
        self.body = RigidBody(body)
        self.weights_sq = np.asarray(cfg.wrench_weights, dtype=float) ** 2
        self.mu = cfg.mu

    def set_mu(self, mu: float) -> None:
        """Change the friction coefficient used for clipping."""
        self.mu = float(mu)

    def solve(self, r: np.ndarray, a: np.ndarray, loaded: np.ndarray, r_action: np.ndarray,
              r_body: np.ndarray) -> StanceResult:
        t0 = time.perf_counter()
        a = np.asarray(a, dtype=float)
        amat = wrench_matrix(r)
        b = self.body.desired_wrench(a, r_action, r_body)
        f = lsq_forces(amat, b, self.weights_sq, self.cfg.regularization, loaded, self.cfg, self.mu)
        status = "lsq" if np.any(loaded) else "no_stance"
        dt = time.perf_counter() - t0
        w = amat @ f.reshape(-1)
        return StanceResult(forces=f, status=status, solve_time=dt, a_desired=a.copy(),
                            a_achieved=self.body.accel_from_wrench(w, r_action, r_body),
                            wrench_desired=b, wrench_achieved=w)
