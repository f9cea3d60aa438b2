"""Stance-force distribution as a QP (OSQP), ROS-free.

Conventions:

- Forces ``f`` (4 feet x 3, world frame, N) are ground-reaction forces: what the ground exerts
  on the foot (fz > 0 pushes the robot up). The joint torques that realise them are
  ``tau = -J' f`` (J = d foot position / d q in world axes): the leg pushes the ground with -f.
- Foot positions ``r`` are relative to the robot's CoM, world axes, m.
- Wrench ``A f`` (6): net force (3) and net moment about the CoM (3), world axes:
  ``A = [[I, I, I, I], [[r_1]x, [r_2]x, [r_3]x, [r_4]x]]``.
- Desired wrench from the action ``a = [a_v, a_w]`` (read in the action frame, rotation
  ``R_a`` to world: body or heading, see the config):
  ``b = [m (R_a a_v + g e_z), I_w R_a a_w]`` with ``I_w = R I_body R'`` (gyroscopic term neglected).
- Achieved acceleration: ``A f`` converted back the same way (``a_v = R_a' ((A f)_force / m - g e_z)``,
  ``a_w = R_a' I_w^-1 (A f)_moment``).

QP (variables f, 12):

    minimise   ||W (A f - b)||^2 + reg ||f||^2
    subject to loaded foot:   fz_min <= fz <= fz_max,  |fx| <= mu fz,  |fy| <= mu fz  (pyramid)
               unloaded foot: f = 0

Set up once with a fixed sparsity pattern (dense upper-triangular P, fixed constraint matrix
of 12 bound rows + 16 pyramid rows); each tick updates ``Px``, ``q``, ``l``, ``u`` in place and
solves warm-started. OSQP is accurate to its tolerances; the solution is then projected exactly
onto the constraints (fz clipped to its bounds, fx, fy to the pyramid, unloaded feet zeroed),
so every returned force satisfies the constraints to machine precision. If OSQP does not report
``solved`` (or ``solved inaccurate``) the closed-form fallback (stance_lsq.py) is used and
reported; ``projection`` in the result says how far the projection moved OSQP's iterate (N).
"""
from __future__ import annotations

import time

import numpy as np
import osqp
import scipy.sparse as sp

from rtl_locomotion.locomotion_config import BodyConfig, StanceConfig
from rtl_locomotion.stance_lsq import lsq_forces
from rtl_locomotion.wrench import N_FEET, N_VAR, RigidBody, StanceResult, project_forces, wrench_matrix

_OK = ("solved", "solved inaccurate")   # OSQP statuses whose iterate is used (then projected)


class StanceQP:
    """OSQP force distribution with a fixed sparsity pattern, updated in place every tick."""

    def __init__(self, cfg: StanceConfig, body: BodyConfig) -> None:
        self.cfg = cfg
        self.body = RigidBody(body)
        self.weights_sq = np.asarray(cfg.wrench_weights, dtype=float) ** 2
        # P: dense upper triangle, column-major order as OSQP stores it
        p_pattern = sp.csc_matrix(np.triu(np.ones((N_VAR, N_VAR))))
        self._p_rows = p_pattern.indices.copy()
        self._p_cols = np.repeat(np.arange(N_VAR), np.diff(p_pattern.indptr))
        self.mu = cfg.mu
        self._a_cons = self._constraints(self.mu)
        pyr_l = np.tile([-np.inf, 0.0, -np.inf, 0.0], N_FEET)
        pyr_u = np.tile([0.0, np.inf, 0.0, np.inf], N_FEET)
        self._l = np.concatenate((np.zeros(N_VAR), pyr_l))
        self._u = np.concatenate((np.zeros(N_VAR), pyr_u))
        # placeholder values: every pattern entry nonzero (ones + diagonal shift, positive definite)
        p0 = sp.csc_matrix((np.where(self._p_rows == self._p_cols, 1.0 + N_VAR, 1.0), self._p_rows,
                            p_pattern.indptr), shape=(N_VAR, N_VAR))
        self.solver = osqp.OSQP()
        self.solver.setup(p0, np.zeros(N_VAR), self._a_cons, self._l.copy(), self._u.copy(),
                          eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel, max_iter=cfg.max_iter, rho=cfg.rho,
                          polishing=cfg.polish, warm_starting=True, verbose=False)

    @staticmethod
    def _constraints(mu: float) -> sp.csc_matrix:
        """12 bound rows (identity) and 4 pyramid rows per foot: fx -+ mu fz, fy -+ mu fz."""
        cons = np.zeros((N_VAR + 4 * N_FEET, N_VAR))
        cons[:N_VAR, :] = np.eye(N_VAR)
        pyramid = np.array([[1.0, 0.0, -mu], [1.0, 0.0, mu], [0.0, 1.0, -mu], [0.0, 1.0, mu]])
        for i in range(N_FEET):
            cons[N_VAR + 4 * i:N_VAR + 4 * i + 4, 3 * i:3 * i + 3] = pyramid
        return sp.csc_matrix(cons)

    def set_mu(self, mu: float) -> None:
        """Change the friction coefficient in place (same sparsity pattern: ``update(Ax=...)``)."""
        if mu != self.mu:
            self.mu = float(mu)
            self.solver.update(Ax=self._constraints(self.mu).data)

    def _bounds(self, loaded: np.ndarray) -> None:
        cfg = self.cfg
        for i in range(N_FEET):
            k = 3 * i
            if loaded[i]:
                fxy = self.mu * cfg.fz_max
                self._l[k:k + 3] = (-fxy, -fxy, cfg.fz_min)
                self._u[k:k + 3] = (fxy, fxy, cfg.fz_max)
            else:
                self._l[k:k + 3] = 0.0
                self._u[k:k + 3] = 0.0

    def solve(self, r: np.ndarray, a: np.ndarray, loaded: np.ndarray, r_action: np.ndarray,
              r_body: np.ndarray) -> StanceResult:
        """Forces for feet at r (4, 3, rel. CoM, world axes), action a (6,), loaded mask (4,)."""
        t0 = time.perf_counter()
        a = np.asarray(a, dtype=float)
        loaded = np.asarray(loaded, dtype=bool)
        amat = wrench_matrix(r)
        b = self.body.desired_wrench(a, r_action, r_body)
        finite = bool(np.all(np.isfinite(amat)) and np.all(np.isfinite(b)))
        if not finite or not loaded.any():
            # nothing to distribute, or non-finite inputs (kept away from the solver's warm start)
            status = "invalid_input" if not finite else "no_stance"
            return self._result(np.zeros((N_FEET, 3)), amat, b, a, r_action, r_body, status,
                                time.perf_counter() - t0)
        aw = amat * self.weights_sq[:, None]
        hess = amat.T @ aw
        hess[np.diag_indices(N_VAR)] += self.cfg.regularization
        grad = -(aw.T @ b)
        self._bounds(loaded)
        self.solver.update(Px=hess[self._p_rows, self._p_cols], q=grad, l=self._l, u=self._u)
        res = self.solver.solve(raise_error=False)
        status = str(res.info.status)
        x = res.x
        fallback = status not in _OK or x is None or not np.all(np.isfinite(x))
        projection = 0.0
        if fallback:
            f = lsq_forces(amat, b, self.weights_sq, self.cfg.regularization, loaded, self.cfg, self.mu)
        else:
            f = project_forces(x, loaded, self.mu, self.cfg.fz_min, self.cfg.fz_max)
            projection = float(np.max(np.abs(f.reshape(-1) - x)))
        out = self._result(f, amat, b, a, r_action, r_body, status, time.perf_counter() - t0)
        out.fallback = fallback
        out.projection = projection
        out.iterations = int(res.info.iter)
        return out

    def _result(self, f: np.ndarray, amat: np.ndarray, b: np.ndarray, a: np.ndarray, r_action: np.ndarray,
                r_body: np.ndarray, status: str, dt: float) -> StanceResult:
        w = amat @ f.reshape(-1)
        return StanceResult(forces=f, status=status, solve_time=dt, a_desired=a.copy(),
                            a_achieved=self.body.accel_from_wrench(w, r_action, r_body),
                            wrench_desired=b, wrench_achieved=w)
