"""HA-Teacher: real-time patch LMI (Theorem 1), certificate check, fallback chain, solve-ahead worker.

ROS-free core of issue 5 (`teacher_node.py` holds the topics). Paper Section IV-C; REFERENCE §2.

At a trigger tick ``k`` the teacher fixes the patch centre ``e* = chi e(k)`` and acts with
``a_HA(t) = F_k (e(t) - e*)``, ``F_k = R_k Q_k^-1``, for the teaching window. ``(Q_k, R_k, T_k)``
satisfy the five LMIs of Theorem 1 at the real-time model ``A(s(k)), B``:

1. ``[[Q, R'], [R, T]] > 0``                                 (Schur block: ``T > F Q F'``)
2. ``I - Cb Q Cb' > 0``, ``Cb = C diag(theta c)^-1``           (certified ellipsoid inside the patch box)
3. ``I - Db T Db' > 0``, ``Db = D diag(d)^-1``                 (actions over the ellipsoid inside A)
4. ``[[beta, e^'], [e^, Q]] >= 0`` with ``beta < 1``          (``e^(k) = e(k) - e*`` inside the ellipsoid;
   the exact Schur form of the paper's ``Q - n diag^2(e^) > 0``, which is also available)
5. ``[[(alpha - (1 + 1/gamma) kappa) Q, Q A' + R' B'], [A Q + B R, Q / (1 + gamma)]] > 0`` (decrease)

plus, by default, Definition 2 stated on the certified ellipsoid ``E = {x' Q^-1 x <= 1}`` (linear in Q):
``alpha C_i Q C_i' <= (c_i - |C_i e*|)^2`` (i: inside S after the first step) and
``alpha^tau C_i Q C_i' <= (eta c_i - |C_i e*|)^2`` (iii: inside L at ``k + tau``). Theorem 1's own
condition ``theta + chi eta < 1`` keeps the patch inside S only for ``e(k)`` on L's boundary; these rows
make the guarantee hold for every certified ``e(k)`` in S \\ L.

**Objective** (so a state always gives the same gain): minimise ``beta + mu/2 |(Q~, R~, T~)|_F^2`` in
normalised units. ``beta`` bounds ``V(k) = e^(k)' P e^(k)``: the smallest certified level of the state, i.e.
the most room to spare; ``mu`` (small) makes the optimum unique. ``beta`` is free, so the same solve
also yields the *best uncertified* gain when ``beta >= 1`` (the state lies outside every certified
ellipsoid); LMIs 1, 2, 3, 5 hold for it, so it is a verified stabilising gain, flagged *uncertified*.

**Certificate**: a solved ``(Q, R, T)`` acts as *certified* only after :func:`check_certificate` builds
every LMI at the actual ``A(s(k))`` in physical units and finds ``lambda_min > 0`` (with a numerical
tolerance), ``e^' Q^-1 e^ < 1`` and the Definition 2 rows; anything else never acts as certified.

The problem is built once (:class:`PatchLMI`): the conic data of Clarabel are assembled from
precomputed basis tensors; per solve only ``A(s(k))``'s block, ``e^`` and the Definition 2 bounds are
written into fixed arrays (no modelling layer, no re-canonicalisation).
"""
from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from rtl_locomotion.teacher_model import (ACTION_DIM, I_H, I_PITCH, I_ROLL, OMEGA, STATE_DIM, VEL, TeacherConfig,
                                          TeacherModel, TeacherSets, load_teacher_config, tau_min)

__all__ = ["PatchLMI", "SolveResult", "Gain", "CertificateCheck", "check_certificate", "Teacher", "TeacherAction",
           "load_teacher_config", "tau_min"]

log = logging.getLogger("rtl.teacher")

_SQRT2 = math.sqrt(2.0)


# --------------------------------------------------------------------------------------------
# svec helpers (Clarabel's PSD triangle: upper triangle, column-major, off-diagonals x sqrt 2)
# --------------------------------------------------------------------------------------------

class _Svec:
    def __init__(self, n: int) -> None:
        pairs = [(i, j) for j in range(n) for i in range(j + 1)]
        self.n = n
        self.size = len(pairs)
        self.r = np.array([i for i, _ in pairs], dtype=int)
        self.c = np.array([j for _, j in pairs], dtype=int)
        self.scale = np.where(self.r == self.c, 1.0, _SQRT2)
        self.pos = np.full((n, n), -1, dtype=int)
        self.pos[self.r, self.c] = np.arange(self.size)
        self.pos[self.c, self.r] = np.arange(self.size)

    def vec(self, m: np.ndarray) -> np.ndarray:
        """svec of the last two axes."""
        return m[..., self.r, self.c] * self.scale

    def mat(self, v: np.ndarray) -> np.ndarray:
        m = np.zeros((self.n, self.n))
        vals = np.asarray(v) / self.scale
        m[self.r, self.c] = vals
        m[self.c, self.r] = vals
        return m

    def basis(self) -> np.ndarray:
        """(size, n, n): the symmetric matrix of each unit svec coordinate."""
        out = np.zeros((self.size, self.n, self.n))
        k = np.arange(self.size)
        vals = 1.0 / self.scale
        out[k, self.r, self.c] = vals
        out[k, self.c, self.r] = vals
        return out


def _lambda_min(m: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (m + m.T))[0])


# --------------------------------------------------------------------------------------------
# Gains, solve results, certificate
# --------------------------------------------------------------------------------------------

@dataclass
class Gain:
    """A patch ``(Q, R, T)`` in physical units at the attitude of ``s`` it was built for; ``F = R Q^-1``."""

    Q: np.ndarray
    R: np.ndarray
    T: np.ndarray
    s: np.ndarray                 # state whose A(s) it was solved (or carried) for
    tick: int                     # tick of the state it was solved for (gain age is measured from it)
    beta: float                   # certified level of the state it was solved for
    origin: str = "solve"         # solve | presolved | default | ...

    @property
    def F(self) -> np.ndarray:
        return np.linalg.solve(self.Q, self.R.T).T

    @property
    def P(self) -> np.ndarray:
        return np.linalg.inv(self.Q)

    def carried_to(self, model: TeacherModel, s: np.ndarray) -> "Gain":
        """The same patch expressed at the attitude of ``s`` (exact for the congruent LMIs, see
        :meth:`TeacherModel.frame`); still to be checked at ``A(s)``."""
        s1, u1 = model.frame(self.s)
        s2, u2 = model.frame(s)
        ms, mu = s1.T @ s2, u1.T @ u2          # x_old = ms x_new etc.
        return Gain(Q=ms.T @ self.Q @ ms, R=mu.T @ self.R @ ms, T=mu.T @ self.T @ mu, s=np.array(s, dtype=float),
                    tick=self.tick, beta=self.beta, origin=self.origin)


@dataclass
class CertificateCheck:
    """Result of the direct numerical check of a gain at one state."""

    lmi_ok: bool                      # LMIs 1, 2, 3, 5 (the gain is a verified stabilising patch)
    contained: bool                   # LMI 4 (e^(k) inside the ellipsoid)
    nominal_ok: bool                  # Definition 2 (i)-(iii) on the nominal model A(s(k)), B
    robust_ok: bool                   # Definition 2 (i)-(iii) for every mismatch allowed by Assumption 1
    certified: bool                   # LMIs + containment + Definition 2 at the configured level
    lambda_min: dict[str, float]      # smallest eigenvalue of each LMI (physical units)
    level: float                      # V(k) = e^' Q^-1 e^
    elapsed_s: float

    @property
    def theorem1(self) -> bool:
        """All five LMIs of Theorem 1 hold at this state."""
        return self.lmi_ok and self.contained

    def failed(self) -> list[str]:
        out = [k for k, v in self.lambda_min.items() if not v > 0.0]
        if not self.nominal_ok:
            out.append("definition2_nominal")
        if not self.robust_ok:
            out.append("definition2_robust")
        return out


def lmi_blocks(Q: np.ndarray, R: np.ndarray, T: np.ndarray, A: np.ndarray, B: np.ndarray,
               e_hat: np.ndarray, cfg: TeacherConfig, sets: TeacherSets) -> dict[str, np.ndarray]:
    """The five LMI matrices of Theorem 1 in physical units (each must be positive definite)."""
    p = cfg.patch
    cb = sets.C / (sets.theta * sets.c)[:, None]
    db = sets.D / sets.d[:, None]
    a_coef = p.alpha - (1.0 + 1.0 / p.gamma) * p.kappa
    acl_q = A @ Q + B @ R
    out = {
        "schur": np.block([[Q, R.T], [R, T]]),
        "patch_box": np.eye(len(sets.c)) - cb @ Q @ cb.T,
        "action_box": np.eye(len(sets.d)) - db @ T @ db.T,
    }
    if cfg.lmi.containment == "paper":
        out["containment"] = Q - STATE_DIM * np.diag(e_hat ** 2)
    else:
        out["containment"] = np.block([[np.ones((1, 1)), e_hat[None, :]], [e_hat[:, None], Q]])
    out["decrease"] = np.block([[a_coef * Q, acl_q.T], [acl_q, Q / (1.0 + p.gamma)]])
    return out


def definition2_bounds(e_star: np.ndarray, tau_rem: int, cfg: TeacherConfig,
                       sets: TeacherSets) -> tuple[np.ndarray, np.ndarray]:
    """Row extents ``r_i`` the certified ellipsoid may have for Definition 2 to follow from V's decay:
    ``sqrt(alpha) r <= c - |C e*|`` (i) and ``alpha^(tau/2) r <= eta c - |C e*|`` (iii) (<= 0: impossible)."""
    ce = np.abs(sets.C @ e_star)
    a = cfg.patch.alpha
    r_i = (sets.c - ce) / math.sqrt(a)
    r_iii = (sets.eta * sets.c - ce) / a ** (0.5 * max(tau_rem, 0))
    return r_i, r_iii


def definition2(F: np.ndarray, Q: np.ndarray, A: np.ndarray, B: np.ndarray, e_hat: np.ndarray,
                e_star: np.ndarray, tau: int, cfg: TeacherConfig, sets: TeacherSets) -> tuple[bool, bool]:
    """Definition 2 over ``tau`` steps from ``e^(k)``: (nominal, robust).

    *nominal*: the closed loop ``x+ = (A + B F) x`` from ``e^(k)``: ``e* + x_j`` in S for ``j = 1..tau``,
    ``F x_j`` in A for ``j = 0..tau-1``, ``e* + x_tau`` in L.
    *robust*: the same for every trajectory the mismatch of Assumption 1 allows
    (``|h(x)|_P <= sqrt(kappa) |x|_P``): each step lies in the nominal point plus a P-ball of radius
    ``delta_j`` (``delta_{j+1} = rho delta_j + sqrt(kappa) |x_j|_P``, ``rho = |A + B F|_P``) and in the
    sublevel set ``V <= alpha^j V(k)`` that LMI 5 guarantees; rows are bounded by the smaller of the two.
    Actions stay in A over the whole certified ellipsoid by LMIs 1 and 3 (checked there).
    """
    acl = A + B @ F
    ce = sets.C @ e_star
    q_rows = np.maximum(np.einsum("ij,jk,ik->i", sets.C, Q, sets.C), 0.0)
    sq_rows = np.sqrt(q_rows)
    g = np.linalg.cholesky(0.5 * (Q + Q.T))                      # Q = G G', |x|_P = |G^-1 x|
    rho = float(np.linalg.norm(np.linalg.solve(g, acl @ g), 2))
    v0 = float(np.sum(np.linalg.solve(g, e_hat) ** 2))
    sk = math.sqrt(cfg.patch.kappa)
    a = cfg.patch.alpha
    x = np.array(e_hat, dtype=float)
    delta = 0.0
    nominal = robust = True
    for j in range(1, tau + 1):
        if not sets.in_A(F @ x):
            nominal = False
        xp = float(np.linalg.norm(np.linalg.solve(g, x)))
        delta = rho * delta + sk * min(xp + delta, math.sqrt(a ** (j - 1) * v0))
        x = acl @ x
        row = np.abs(ce + sets.C @ x)
        lyap = np.abs(ce) + math.sqrt(a ** j * v0) * sq_rows
        worst = np.minimum(row + delta * sq_rows, lyap)
        bound = sets.eta * sets.c if j == tau else sets.c
        if np.any(row > bound):
            nominal = False
        if np.any(worst > bound):
            robust = False
        if not (nominal or robust):
            break
    return nominal, robust


def check_certificate(gain: Gain, A: np.ndarray, B: np.ndarray, e: np.ndarray, e_star: np.ndarray, tau_rem: int,
                      cfg: TeacherConfig, sets: TeacherSets) -> CertificateCheck:
    """Check every LMI of Theorem 1 at the actual ``A`` (smallest eigenvalue > 0), the containment
    of ``e^ = e - e*`` and Definition 2 over the ``tau_rem`` steps left (see :func:`definition2`).
    ``certified`` follows ``cfg.lmi.certify``: ``theorem1`` (the five LMIs), ``nominal`` or ``robust``
    (the five LMIs and Definition 2 on the nominal model, or under Assumption 1)."""
    t0 = time.perf_counter()
    lam: dict[str, float] = {}
    e_hat = np.asarray(e, dtype=float) - np.asarray(e_star, dtype=float)
    fail = CertificateCheck(False, False, False, False, False, lam, math.inf, 0.0)
    try:
        if not (np.all(np.isfinite(gain.Q)) and np.all(np.isfinite(gain.R)) and np.all(np.isfinite(gain.T))
                and np.all(np.isfinite(e_hat)) and np.all(np.isfinite(A))):
            fail.elapsed_s = time.perf_counter() - t0
            return fail
        blocks = lmi_blocks(gain.Q, gain.R, gain.T, A, B, e_hat, cfg, sets)
        tol = cfg.lmi.check_tolerance
        for name, m in blocks.items():
            lmin = _lambda_min(m)
            scale = max(1.0, float(np.linalg.norm(m, 2)))
            lam[name] = lmin if lmin > tol * scale else min(lmin, 0.0)
        lmi_ok = all(lam[k] > 0.0 for k in ("schur", "patch_box", "action_box", "decrease"))
        level = float(e_hat @ np.linalg.solve(gain.Q, e_hat))
        contained = lam["containment"] > 0.0 and level < 1.0
        nominal = robust = False
        if lmi_ok:
            nominal, robust = definition2(gain.F, gain.Q, A, B, e_hat, e_star, tau_rem, cfg, sets)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        fail.elapsed_s = time.perf_counter() - t0
        return fail
    mode = cfg.lmi.certify
    d2 = True if mode == "theorem1" else (nominal if mode == "nominal" else robust)
    return CertificateCheck(lmi_ok, contained, nominal, robust, lmi_ok and contained and d2, lam, level,
                            time.perf_counter() - t0)


@dataclass
class SolveResult:
    """Outcome of one patch solve."""

    status: str                     # solved | infeasible | timeout | numerical | error
    gain: Gain | None
    beta: float                     # optimal level of the state (inf if none)
    solve_time_s: float             # wall time of the whole call (assembly + solver)
    solver_time_s: float            # inside the interior-point solver
    iterations: int = 0
    detail: str = ""


# --------------------------------------------------------------------------------------------
# The patch LMI, built once
# --------------------------------------------------------------------------------------------

class PatchLMI:
    """The five LMIs of Theorem 1 (+ Definition 2 rows) as a fixed conic program for Clarabel.

    Decision vector ``z = [svec(Q~) (55), vec(R~) (60), svec(T~) (21), beta]`` in normalised units
    ``e = N x``, ``a = M u`` (``N = diag(state_scale)``, ``M = diag(action scale from D, d)``), so that
    ``Q = N Q~ N``, ``R = M R~ N``, ``T = M T~ M``: every LMI is congruent to its physical form, so
    feasibility is unchanged and the numbers stay well scaled.
    """

    def __init__(self, cfg: TeacherConfig) -> None:
        import clarabel  # solver import is local: the coordinator and the configs never need it

        self._clarabel = clarabel
        self.cfg = cfg
        self.model = cfg.teacher_model()
        self.sets = cfg.teacher_sets()
        n, m = STATE_DIM, ACTION_DIM
        p, q = len(self.sets.c), len(self.sets.d)
        pc = cfg.patch
        self.n_state = n
        lim = self.sets.action_limits()
        if not np.all(np.isfinite(lim)):
            lim = np.where(np.isfinite(lim), lim, 1.0)
        self.N = np.array(cfg.lmi.state_scale, dtype=float)
        self.M = lim.astype(float)
        self.B = self.model.B()
        self.Bt = (self.B * self.M[None, :]) / self.N[:, None]   # N^-1 B M
        self.sq, self.st = _Svec(n), _Svec(m)
        nq, nr, nt = self.sq.size, m * n, self.st.size
        self.iq = slice(0, nq)
        self.ir = slice(nq, nq + nr)
        self.it = slice(nq + nr, nq + nr + nt)
        self.ib = nq + nr + nt
        nz = self.nz = self.ib + 1
        self.paper_form = cfg.lmi.containment == "paper"
        delta = cfg.lmi.margin

        eq = self.sq.basis()                                       # (55, 10, 10)
        er = np.zeros((nr, m, n))
        er[np.arange(nr), np.arange(nr) // n, np.arange(nr) % n] = 1.0
        et = self.st.basis()                                       # (21, 6, 6)
        self._eq = eq

        rows_a: list[np.ndarray] = []
        rows_b: list[np.ndarray] = []
        cones: list = []

        def add_psd(coef: np.ndarray, const: np.ndarray) -> int:
            """coef (nz, nb, nb), const (nb, nb): M(z) = const + sum z_j coef_j >= delta I."""
            nb = const.shape[0]
            sv = _Svec(nb)
            start = sum(r.shape[0] for r in rows_a)
            rows_a.append(-sv.vec(coef).T)
            rows_b.append(sv.vec(const - delta * np.eye(nb)))
            cones.append(clarabel.PSDTriangleConeT(nb) if nb > 1 else clarabel.NonnegativeConeT(1))
            return start

        # 1. Schur block [[Q, R'], [R, T]]
        c1 = np.zeros((nz, n + m, n + m))
        c1[self.iq, :n, :n] = eq
        c1[self.ir, n:, :n] = er
        c1[self.ir, :n, n:] = er.transpose(0, 2, 1)
        c1[self.it, n:, n:] = et
        add_psd(c1, np.zeros((n + m, n + m)))
        # 2. patch box I - Cb Q Cb'
        cb = (self.sets.C / (self.sets.theta * self.sets.c)[:, None]) * self.N[None, :]
        c2 = np.zeros((nz, p, p))
        c2[self.iq] = -np.einsum("ia,kab,jb->kij", cb, eq, cb)
        add_psd(c2, np.eye(p))
        # 3. action box I - Db T Db'
        db = (self.sets.D / self.sets.d[:, None]) * self.M[None, :]
        c3 = np.zeros((nz, q, q))
        c3[self.it] = -np.einsum("ia,kab,jb->kij", db, et, db)
        add_psd(c3, np.eye(q))
        # 4. containment
        if self.paper_form:
            # Q~ - t n diag^2(x) >= delta I, maximise t (beta = 1/t); x enters the t column per solve.
            c4 = np.zeros((nz, n, n))
            c4[self.iq] = eq
            self._c4_start = add_psd(c4, np.zeros((n, n)))
            self._sv4 = _Svec(n)
        else:
            c4 = np.zeros((nz, n + 1, n + 1))
            c4[self.iq, 1:, 1:] = eq
            c4[self.ib, 0, 0] = 1.0
            self._c4_start = add_psd(c4, np.zeros((n + 1, n + 1)))
            self._sv4 = _Svec(n + 1)
        # 5. decrease block (A-dependent off-diagonal filled per solve)
        a_coef = pc.alpha - (1.0 + 1.0 / pc.gamma) * pc.kappa
        b_coef = 1.0 / (1.0 + pc.gamma)
        c5 = np.zeros((nz, 2 * n, 2 * n))
        c5[self.iq, :n, :n] = a_coef * eq
        c5[self.iq, n:, n:] = b_coef * eq
        bt_er = np.einsum("ab,kbc->kac", self.Bt, er)               # (60, 10, 10)
        c5[self.ir, n:, :n] = bt_er
        c5[self.ir, :n, n:] = bt_er.transpose(0, 2, 1)
        self._c5_start = add_psd(c5, np.zeros((2 * n, 2 * n)))
        sv5 = _Svec(2 * n)
        # svec positions of the bottom-left block entry (n + r, c) -> upper triangle (c, n + r)
        self._c5_pos = self._c5_start + sv5.pos[np.arange(n)[None, :], n + np.arange(n)[:, None]]  # [r, c]
        # 6. Definition 2 rows: r_i^2 - c_i' Q~ c_i >= 0 for (i) and (iii)
        self.use_d2 = cfg.lmi.definition2_rows
        if self.use_d2:
            cn = self.sets.C * self.N[None, :]
            quad = np.einsum("ia,kab,ib->ki", cn, eq, cn)           # (55, p)
            a6 = np.zeros((2 * p, nz))
            a6[:p, self.iq] = quad.T
            a6[p:, self.iq] = quad.T
            self._d2_start = sum(r.shape[0] for r in rows_a)
            rows_a.append(a6)
            rows_b.append(np.zeros(2 * p))
            cones.append(clarabel.NonnegativeConeT(2 * p))
        self.cones = cones
        self.A_dense = np.vstack(rows_a)
        self.b = np.concatenate(rows_b)
        self.b0 = self.b.copy()
        # Sparsity pattern: the structural non-zeros for any attitude (a generic rotation fills R's block).
        generic = np.zeros(n)
        generic[1:4] = (0.3, 0.2, 0.4)
        self._fill_A(self.model.A(generic))
        mask = self.A_dense != 0.0
        if self.paper_form:
            mask[self._c4_start + self._sv4.pos[np.arange(n), np.arange(n)], self.ib] = True
        self._mask = mask
        cols, rows = np.nonzero(mask.T)                             # column-major order
        self._flat = rows * nz + cols
        csc = sp.csc_matrix((self.A_dense.ravel()[self._flat], (rows, cols)), shape=self.A_dense.shape)
        csc.sort_indices()
        self._csc = csc
        # objective: beta (or -t) + mu/2 |z_QRT|^2
        self.q = np.zeros(nz)
        self.q[self.ib] = -1.0 if self.paper_form else 1.0
        mu = cfg.lmi.regularization
        pdiag = np.full(nz, mu)
        pdiag[self.ib] = 0.0
        self.P = sp.diags(pdiag).tocsc()
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        self.settings.max_iter = cfg.solver.max_iter
        self.settings.tol_gap_abs = cfg.solver.tol_gap
        self.settings.tol_gap_rel = cfg.solver.tol_gap
        self.settings.tol_feas = cfg.solver.tol_feas
        self.settings.presolve_enable = False
        self.settings.chordal_decomposition_enable = False

    # --- per-solve data -------------------------------------------------------------------
    def _fill_A(self, A: np.ndarray) -> None:
        at = (A * self.N[None, :]) / self.N[:, None]                # N^-1 A N
        x = np.einsum("rb,kbc->krc", at, self._eq)                  # (55, r, c) = (A~ E_k)[r, c]
        self.A_dense[self._c5_pos.ravel()[:, None], np.arange(self.sq.size)[None, :]] = \
            -_SQRT2 * x.reshape(self.sq.size, -1).T

    def _fill_b(self, x: np.ndarray, e_star: np.ndarray, tau_rem: int) -> bool:
        """Write the state into b (and the paper form's t column into A); False if D2 rows are impossible."""
        self.b[:] = self.b0
        n = self.n_state
        if self.paper_form:
            # coefficient of t: -n diag^2(x) on the diagonal -> A column is +svec(n diag^2 x)
            d = self._sv4.pos[np.arange(n), np.arange(n)] + self._c4_start
            self.A_dense[self._c4_start:self._c4_start + self._sv4.size, self.ib] = 0.0
            self.A_dense[d, self.ib] = n * x ** 2
        else:
            sv = self._sv4
            pos = sv.pos[0, 1:] + self._c4_start                    # entries (0, 1 + i)
            self.b[pos] = _SQRT2 * x
        if self.use_d2:
            r_i, r_iii = definition2_bounds(e_star, tau_rem, self.cfg, self.sets)
            if np.any(r_i <= 0.0) or np.any(r_iii <= 0.0):
                return False
            p = len(r_i)
            self.b[self._d2_start:self._d2_start + p] = r_i ** 2
            self.b[self._d2_start + p:self._d2_start + 2 * p] = r_iii ** 2
        return True

    def solve(self, s: np.ndarray, e: np.ndarray, e_star: np.ndarray, tau_rem: int | None = None,
              tick: int = 0, time_limit_s: float | None = None) -> SolveResult:
        """Solve the patch for state ``s`` (its A(s)), error ``e`` and centre ``e*``; never raises."""
        t0 = time.perf_counter()
        tau_rem = self.cfg.patch.tau if tau_rem is None else tau_rem
        try:
            s = np.asarray(s, dtype=float)
            x = (np.asarray(e, dtype=float) - np.asarray(e_star, dtype=float)) / self.N
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(s))):
                return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0, detail="non-finite input")
            self._fill_A(self.model.A(s))
            if not self._fill_b(x, np.asarray(e_star, dtype=float), tau_rem):
                return SolveResult("infeasible", None, math.inf, time.perf_counter() - t0, 0.0,
                                   detail="Definition 2 impossible: |C e*| >= eta c")
            self._csc.data[:] = self.A_dense.ravel()[self._flat]
            st = self.settings
            st.time_limit = float(time_limit_s if time_limit_s is not None else self.cfg.solver.time_limit_s)
            solver = self._clarabel.DefaultSolver(self.P, self.q, self._csc, self.b, self.cones, st)
            sol = solver.solve()
        except Exception as err:  # noqa: BLE001 - the control path must never see an exception
            return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0, detail=repr(err))
        status = str(sol.status)
        z = np.asarray(sol.x)
        solver_time = float(sol.solve_time)
        if status in ("PrimalInfeasible", "DualInfeasible", "AlmostPrimalInfeasible", "AlmostDualInfeasible"):
            return SolveResult("infeasible", None, math.inf, time.perf_counter() - t0, solver_time,
                               int(sol.iterations), status)
        if status == "MaxTime":
            return SolveResult("timeout", None, math.inf, time.perf_counter() - t0, solver_time,
                               int(sol.iterations), status)
        if status not in ("Solved", "AlmostSolved") or not np.all(np.isfinite(z)):
            return SolveResult("numerical", None, math.inf, time.perf_counter() - t0, solver_time,
                               int(sol.iterations), status)
        qt = self.sq.mat(z[self.iq])
        rt = z[self.ir].reshape(ACTION_DIM, STATE_DIM)
        tt = self.st.mat(z[self.it])
        Q = self.N[:, None] * qt * self.N[None, :]
        R = self.M[:, None] * rt * self.N[None, :]
        T = self.M[:, None] * tt * self.M[None, :]
        beta = 1.0 / z[self.ib] if self.paper_form and z[self.ib] > 0 else (math.inf if self.paper_form else
                                                                              float(z[self.ib]))
        gain = Gain(Q=Q, R=R, T=T, s=s.copy(), tick=tick, beta=float(beta))
        return SolveResult("solved", gain, float(beta), time.perf_counter() - t0, solver_time, int(sol.iterations),
                           status)


# --------------------------------------------------------------------------------------------
# The structured (channel) form: same LMIs, solved in the attitude-free frame, block by block
# --------------------------------------------------------------------------------------------

class _Conic:
    """Tiny helper that assembles ``A z + s = b, s in K`` from named variable blocks."""

    def __init__(self) -> None:
        self.vars: dict[str, tuple[int, int]] = {}
        self.nz = 0
        self.rows_a: list[np.ndarray] = []
        self.rows_b: list[np.ndarray] = []
        self.cones: list[tuple[str, int]] = []
        self.nrows = 0

    def var(self, name: str, size: int) -> slice:
        self.vars[name] = (self.nz, size)
        self.nz += size
        return slice(self.nz - size, self.nz)

    def _rows(self, coefs: dict[str, np.ndarray], const: np.ndarray, kind: str, dim: int) -> int:
        """coefs: var -> (size, L) row coefficients of M(z) = const + sum; stored as s = b - A z."""
        L = const.shape[0]
        a = np.zeros((L, 0))
        start = self.nrows
        self.rows_a.append((coefs, L))  # type: ignore[arg-type]
        self.rows_b.append(const.copy())
        self.cones.append((kind, dim))
        self.nrows += L
        del a
        return start

    def psd(self, coefs: dict[str, np.ndarray], const: np.ndarray, delta: float) -> int:
        """M(z) = const + sum_v sum_j z_vj coefs[v][j] >= delta I (coefs[v]: (size_v, nb, nb))."""
        nb = const.shape[0]
        if nb == 1:
            return self.nonneg({k: v[:, 0, 0][:, None] for k, v in coefs.items()}, const[0:1, 0] - delta)
        sv = _Svec(nb)
        return self._rows({k: sv.vec(v) for k, v in coefs.items()}, sv.vec(const - delta * np.eye(nb)), "psd", nb)

    def nonneg(self, coefs: dict[str, np.ndarray], const: np.ndarray) -> int:
        """const + sum_v coefs[v].T z_v >= 0 elementwise (coefs[v]: (size_v, L))."""
        return self._rows(coefs, np.asarray(const, dtype=float), "nonneg", len(const))

    def build(self, clarabel):  # noqa: ANN001
        a = np.zeros((self.nrows, self.nz))
        r0 = 0
        for coefs, L in self.rows_a:  # type: ignore[misc]
            for name, c in coefs.items():
                start, size = self.vars[name]
                a[r0:r0 + L, start:start + size] = -c.T
            r0 += L
        b = np.concatenate(self.rows_b)
        cones = []
        for kind, dim in self.cones:
            if kind == "psd":
                cones.append(clarabel.PSDTriangleConeT(dim))
            elif cones and isinstance(cones[-1], clarabel.NonnegativeConeT) and False:
                pass
            else:
                cones.append(clarabel.NonnegativeConeT(dim))
        return sp.csc_matrix(a), b, cones


@dataclass(frozen=True)
class _Channel:
    states: tuple[int, ...]       # canonical state indices (position first)
    action: int
    rows: tuple[int, ...]         # safety rows of C living in this channel


class ChannelPatchLMI:
    """Theorem 1's LMIs with ``(Q, R, T)`` block-diagonal over the model's decoupled channels.

    In the attitude-free frame of :meth:`TeacherModel.frame` the model splits into ``(h, vz | a_z)``,
    ``(vx | a_x)``, ``(vy | a_y)`` and ``(roll|pitch|yaw, w'_x|y|z | a'_w)``; restricted to block-diagonal
    ``Q0, R0, T0`` every LMI separates by channel except containment, which becomes
    ``[[beta_b, x_b'], [x_b, Q_b]] >= 0`` with ``sum beta_b <= beta``. A solution maps back to physical
    units at the attitude of ``s`` by ``Q = S' Q0 S, R = U' R0 S, T = U' T0 U`` and satisfies the five LMIs
    at ``A(s)`` exactly (it is still checked there). The data do not depend on the attitude at all:
    a solve only rewrites the state part of ``b``. Applicable when every safety row lives in one channel
    and has no angular-velocity column, ``D`` is diagonal with equal bounds on ``a_w``, and the
    containment uses the Schur form; otherwise :class:`PatchLMI` is used.
    """

    CHANNELS = ((I_H, 6), (4,), (5,), (I_ROLL, 7), (I_PITCH, 8), (3, 9))
    ACTIONS = (2, 0, 1, 3, 4, 5)

    @staticmethod
    def applicable(cfg: TeacherConfig) -> tuple[bool, str]:
        sets = cfg.teacher_sets()
        if cfg.lmi.containment != "schur":
            return False, "containment form 'paper' needs the full problem"
        if np.any(np.abs(sets.C[:, OMEGA]) > 0):
            return False, "a safety row has angular-velocity columns"
        for row in sets.C:
            support = set(np.flatnonzero(np.abs(row) > 0))
            if not any(support <= set(ch) for ch in ChannelPatchLMI.CHANNELS):
                return False, "a safety row spans several channels"
        dn = sets.D / sets.d[:, None]
        if np.any(np.count_nonzero(np.abs(dn) > 0, axis=1) != 1):
            return False, "an action row spans several inputs"
        lim = sets.action_limits()
        if not np.all(np.isfinite(lim)) or not np.allclose(lim[3:], lim[3]):
            return False, "angular-acceleration bounds must be finite and equal"
        # every input limited by exactly one row: the matrix form is then elementwise
        if sorted(np.flatnonzero(np.abs(dn) > 0) % ACTION_DIM) != list(range(ACTION_DIM)) or len(dn) != ACTION_DIM:
            return False, "D must bound each input by exactly one row"
        return True, ""

    def __init__(self, cfg: TeacherConfig) -> None:
        import clarabel

        ok, why = self.applicable(cfg)
        if not ok:
            raise ValueError(why)
        self._clarabel = clarabel
        self.cfg = cfg
        self.model = cfg.teacher_model()
        self.sets = cfg.teacher_sets()
        pc, lc = cfg.patch, cfg.lmi
        T = self.model.period
        self.N = np.array(lc.state_scale, dtype=float)
        self.M = self.sets.action_limits().astype(float)
        a_coef = pc.alpha - (1.0 + 1.0 / pc.gamma) * pc.kappa
        b_coef = 1.0 / (1.0 + pc.gamma)
        delta = lc.margin
        cb_full = self.sets.C / (self.sets.theta * self.sets.c)[:, None]
        self.channels: list[_Channel] = []
        for states, act in zip(self.CHANNELS, self.ACTIONS):
            rows = tuple(i for i, row in enumerate(self.sets.C)
                         if set(np.flatnonzero(np.abs(row) > 0)) <= set(states))
            self.channels.append(_Channel(states, act, rows))
        cp = _Conic()
        self._slots_x: list[tuple[int, int, int]] = []    # (b index, state index, scale sign) for containment
        self._d2_rows: list[tuple[int, int, str]] = []    # (b index, safety row, 'i'|'iii')
        self._var: list[dict[str, slice]] = []
        beta_terms: dict[str, np.ndarray] = {}
        for bi, ch in enumerate(self.channels):
            nb = len(ch.states)
            sq = _Svec(nb)
            vq = cp.var(f"q{bi}", sq.size)
            vr = cp.var(f"r{bi}", nb)
            vt = cp.var(f"t{bi}", 1)
            vb = cp.var(f"b{bi}", 1)
            self._var.append({"q": vq, "r": vr, "t": vt, "b": vb})
            eq = sq.basis()                                            # (size, nb, nb)
            er = np.eye(nb)[:, None, :]                                # (nb, 1, nb) unit rows
            # normalised channel model
            n_b = self.N[list(ch.states)]
            m_b = self.M[ch.action]
            a_b = np.eye(nb)
            b_b = np.zeros((nb, 1))
            if nb == 2:
                a_b[0, 1] = T * n_b[1] / n_b[0]
                b_b[1, 0] = T * m_b / n_b[1]
            else:
                b_b[0, 0] = T * m_b / n_b[0]
            # 1. Schur [[Q, R'], [R, T]]
            c_q = np.zeros((sq.size, nb + 1, nb + 1))
            c_q[:, :nb, :nb] = eq
            c_r = np.zeros((nb, nb + 1, nb + 1))
            c_r[:, nb, :nb] = er[:, 0, :]
            c_r[:, :nb, nb] = er[:, 0, :]
            c_t = np.zeros((1, nb + 1, nb + 1))
            c_t[0, nb, nb] = 1.0
            cp.psd({f"q{bi}": c_q, f"r{bi}": c_r, f"t{bi}": c_t}, np.zeros((nb + 1, nb + 1)), delta)
            # 3. action box: 1 - T~ >= delta (normalised input: |u| <= 1)
            cp.nonneg({f"t{bi}": -np.ones((1, 1))}, np.array([1.0 - delta]))
            # 2. patch box rows of this channel
            if ch.rows:
                cbn = cb_full[list(ch.rows)][:, list(ch.states)] * n_b[None, :]
                c2 = -np.einsum("ia,kab,jb->kij", cbn, eq, cbn)
                cp.psd({f"q{bi}": c2}, np.eye(len(ch.rows)), delta)
            # 4. containment [[beta_b, x'], [x, Q]] >= 0
            c4q = np.zeros((sq.size, nb + 1, nb + 1))
            c4q[:, 1:, 1:] = eq
            c4b = np.zeros((1, nb + 1, nb + 1))
            c4b[0, 0, 0] = 1.0
            start = cp.psd({f"q{bi}": c4q, f"b{bi}": c4b}, np.zeros((nb + 1, nb + 1)), 0.0)
            sv4 = _Svec(nb + 1)
            for j, st in enumerate(ch.states):
                self._slots_x.append((start + int(sv4.pos[0, 1 + j]), st, 0))
            # 5. decrease [[a Q, (A Q + B R)'], [A Q + B R, b Q]]
            c5q = np.zeros((sq.size, 2 * nb, 2 * nb))
            aq = np.einsum("ab,kbc->kac", a_b, eq)
            c5q[:, :nb, :nb] = a_coef * eq
            c5q[:, nb:, nb:] = b_coef * eq
            c5q[:, nb:, :nb] = aq
            c5q[:, :nb, nb:] = aq.transpose(0, 2, 1)
            br = np.einsum("ab,kbc->kac", b_b, er)                     # (nb, nb, nb)
            c5r = np.zeros((nb, 2 * nb, 2 * nb))
            c5r[:, nb:, :nb] = br
            c5r[:, :nb, nb:] = br.transpose(0, 2, 1)
            cp.psd({f"q{bi}": c5q, f"r{bi}": c5r}, np.zeros((2 * nb, 2 * nb)), delta)
            # 6. Definition 2 rows (optional): r^2 - c' Q c >= 0
            if lc.definition2_rows:
                for i in ch.rows:
                    cn = self.sets.C[i, list(ch.states)] * n_b
                    quad = np.einsum("a,kab,b->k", cn, eq, cn)[:, None]
                    for kind in ("i", "iii"):
                        idx = cp.nonneg({f"q{bi}": -quad}, np.zeros(1))
                        self._d2_rows.append((idx, i, kind))
            beta_terms[f"b{bi}"] = -np.ones((1, 1))
        vbeta = cp.var("beta", 1)
        beta_terms["beta"] = np.ones((1, 1))
        cp.nonneg(beta_terms, np.zeros(1))                               # beta - sum beta_b >= 0
        self.nz = cp.nz
        self.ib = vbeta.start
        self.A, self.b0, self.cones = cp.build(clarabel)
        self.b = self.b0.copy()
        # objective: beta - mu_q sum tr(Q~_b) + mu/2 |R~|^2
        mu = lc.regularization
        self.q = np.zeros(self.nz)
        self.q[self.ib] = 1.0
        pdiag = np.zeros(self.nz)
        for bi, ch in enumerate(self.channels):
            v = self._var[bi]
            sq = _Svec(len(ch.states))
            qsl = np.arange(v["q"].start, v["q"].stop)
            self.q[qsl[sq.r == sq.c]] = -mu
            pdiag[v["r"]] = mu
        self.P = sp.diags(pdiag).tocsc()
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        self.settings.max_iter = cfg.solver.max_iter
        self.settings.tol_gap_abs = cfg.solver.tol_gap
        self.settings.tol_gap_rel = cfg.solver.tol_gap
        self.settings.tol_feas = cfg.solver.tol_feas
        self.settings.presolve_enable = False
        self.settings.chordal_decomposition_enable = False
        self.settings.max_threads = 1

    def solve(self, s: np.ndarray, e: np.ndarray, e_star: np.ndarray, tau_rem: int | None = None,
              tick: int = 0, time_limit_s: float | None = None) -> SolveResult:
        """Same contract as :meth:`PatchLMI.solve`."""
        t0 = time.perf_counter()
        tau_rem = self.cfg.patch.tau if tau_rem is None else tau_rem
        try:
            s = np.asarray(s, dtype=float)
            e_star = np.asarray(e_star, dtype=float)
            e_hat = np.asarray(e, dtype=float) - e_star
            if not (np.all(np.isfinite(e_hat)) and np.all(np.isfinite(s)) and np.all(np.isfinite(e_star))):
                return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0, detail="non-finite input")
            big_s, big_u = self.model.frame(s)
            x0 = (big_s @ e_hat) / self.N                                # canonical, normalised
            b = self.b
            b[:] = self.b0
            for idx, st, _ in self._slots_x:
                b[idx] = _SQRT2 * x0[st]
            if self._d2_rows:
                r_i, r_iii = definition2_bounds(e_star, tau_rem, self.cfg, self.sets)
                if np.any(r_i <= 0.0) or np.any(r_iii <= 0.0):
                    return SolveResult("infeasible", None, math.inf, time.perf_counter() - t0, 0.0,
                                       detail="Definition 2 impossible: |C e*| >= eta c")
                for idx, i, kind in self._d2_rows:
                    b[idx] = (r_i[i] if kind == "i" else r_iii[i]) ** 2
            st_ = self.settings
            st_.time_limit = float(time_limit_s if time_limit_s is not None else self.cfg.solver.time_limit_s)
            solver = self._clarabel.DefaultSolver(self.P, self.q, self.A, b, self.cones, st_)
            sol = solver.solve()
        except Exception as err:  # noqa: BLE001
            return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0, detail=repr(err))
        status = str(sol.status)
        solver_time = float(sol.solve_time)
        z = np.asarray(sol.x)
        if status in ("PrimalInfeasible", "DualInfeasible", "AlmostPrimalInfeasible", "AlmostDualInfeasible"):
            return SolveResult("infeasible", None, math.inf, time.perf_counter() - t0, solver_time,
                               int(sol.iterations), status)
        if status == "MaxTime":
            return SolveResult("timeout", None, math.inf, time.perf_counter() - t0, solver_time,
                               int(sol.iterations), status)
        if status not in ("Solved", "AlmostSolved") or not np.all(np.isfinite(z)):
            return SolveResult("numerical", None, math.inf, time.perf_counter() - t0, solver_time,
                               int(sol.iterations), status)
        q0 = np.zeros((STATE_DIM, STATE_DIM))
        r0 = np.zeros((ACTION_DIM, STATE_DIM))
        t0m = np.zeros((ACTION_DIM, ACTION_DIM))
        for bi, ch in enumerate(self.channels):
            v = self._var[bi]
            idx = list(ch.states)
            q0[np.ix_(idx, idx)] = _Svec(len(idx)).mat(z[v["q"]])
            r0[ch.action, idx] = z[v["r"]]
            t0m[ch.action, ch.action] = z[v["t"]][0]
        Q0 = self.N[:, None] * q0 * self.N[None, :]
        R0 = self.M[:, None] * r0 * self.N[None, :]
        T0 = self.M[:, None] * t0m * self.M[None, :]
        Q = big_s.T @ Q0 @ big_s
        R = big_u.T @ R0 @ big_s
        Tm = big_u.T @ T0 @ big_u
        beta = float(z[self.ib])
        gain = Gain(Q=Q, R=R, T=Tm, s=s.copy(), tick=tick, beta=beta)
        return SolveResult("solved", gain, beta, time.perf_counter() - t0, solver_time, int(sol.iterations), status)
