"""HA-Teacher: real-time patch LMI (Theorem 1), certificate check, fallback chain, solve-ahead worker.

ROS-free core of issue 5 (`teacher_node.py` holds the topics). Paper Section IV-C; REFERENCE §2;
the choices and measurements are in ``docs/teacher.md``.

At a trigger tick ``k`` the teacher fixes the patch centre ``e*`` (``chi e(k)``, made a rest point of A)
and acts with ``a_HA(t) = F_k (e(t) - e*)``, ``F_k = R_k Q_k^-1``, for the teaching window.
``(Q_k, R_k, T_k)`` satisfy the five LMIs of Theorem 1 at the real-time model ``A(s(k)), B(s(k))``:

1. ``[[Q, R'], [R, T]] > 0``                                 (Schur block: ``T > F Q F'``)
2. ``I - Cb Q Cb' > 0``, ``Cb = C diag(theta c)^-1``           (certified ellipsoid inside the patch box)
3. ``I - Db T Db' > 0``, ``Db = D diag(d)^-1``                 (actions over the ellipsoid inside A)
4. ``[[beta, e^'], [e^, Q]] >= 0`` with ``beta < 1``          (``e^(k) = e(k) - e*`` inside the ellipsoid;
   the exact Schur form of the paper's ``Q - n diag^2(e^) > 0``, which is also available)
5. ``[[(alpha - (1 + 1/gamma) kappa) Q, Q A' + R' B'], [A Q + B R, Q / (1 + gamma)]] > 0`` (decrease)

**Objective** (so a state always gives the same gain): minimise ``beta`` -- it bounds the level
``V(k) = e^(k)' P e^(k)`` of the state in its certified ellipsoid: the most room to spare -- then, with a
small weight ``mu`` in normalised units, the largest ellipsoid (``-tr Q~``) and the smallest gain
(``|R~|^2``, plus ``0.01 |Q~|^2`` so that the optimum is unique). ``beta`` is free, so the same solve
also yields the *best uncertified* gain when ``beta >= 1``: LMIs 1, 2, 3, 5 hold for it, a verified
stabilising gain whose ellipsoid does not contain the state, flagged *uncertified*.

**Certificate**: a solved ``(Q, R, T)`` acts as *certified* only after :func:`check_certificate` builds
every LMI at the actual ``A(s(k))`` in physical units and finds ``lambda_min > 0`` (with a numerical
tolerance), ``e^' Q^-1 e^ < 1`` and Definition 2 over the window (:func:`definition2`: Theorem 1's
``theta + chi eta < 1`` keeps the patch inside S only for ``e(k)`` on L's boundary, so (i)-(iii) are
checked directly, on the nominal model or for every mismatch of Assumption 1).

The problem is built once: :class:`ReducedPatchLMI` (the fast path) solves an exactly equivalent,
smaller form; :class:`PatchLMI` the full 10-state one. Clarabel gets prebuilt sparse data; a solve
only writes the state (and for the full form ``A(s(k))``'s block) into fixed arrays. :func:`solve_patch`
runs the stage cascade and the checks; :class:`Teacher` adds the trigger logic, the worker and the
fallback chain.
"""
from __future__ import annotations

import functools
import logging
import math
import threading
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Iterable

import numpy as np
import scipy.sparse as sp

from rtl_locomotion.teacher_model import (ACTION_DIM, I_H, I_PITCH, I_ROLL, OMEGA, STATE_DIM, TeacherAction,
                                          TeacherConfig, TeacherModel, TeacherSets, best_gamma, load_teacher_config,
                                          standstill_action, tau_min)

__all__ = ["PatchLMI", "ReducedPatchLMI", "make_solver", "SolveResult", "Gain", "CertificateCheck",
           "check_certificate", "definition2", "SolveAheadWorker", "Teacher", "TeacherAction", "load_teacher_config",
           "tau_min"]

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
    return float(np.linalg.eigvalsh(m, UPLO="L")[0])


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
    lmi_elapsed_s: float = 0.0        # the eigenvalue checks alone
    worst_row: float = math.inf       # max over the window of |C e| / c on the nominal model (1 = edge of S)

    def rank(self) -> tuple[float, float]:
        """Order of preference among uncertified but LMI-verified gains: the nominal trajectory that
        stays deepest inside S first, then the smallest level of the state in the ellipsoid (ties within
        ``solver.rank_tolerance``: :func:`freshest_of_best`)."""
        return (max(self.worst_row - 1.0, 0.0), self.level)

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


def freshest_of_best(cands: list[tuple[str, CertificateCheck]], rtol: float) -> tuple[str, CertificateCheck]:
    """The LMI-verified ``(origin, check)`` of best :meth:`CertificateCheck.rank`, where candidates that rank
    the same within ``rtol`` (absolute on the S excess, relative on the level) count as tied and the gain
    solved for the latest state wins: at a trigger, the solve for the trigger state itself (age 0) over an
    older gain that checks the same at this state to within rounding. Each check carries its ``gain``."""
    ranked = [(c, c[1].rank()) for c in cands]
    excess, level = min(r for _, r in ranked)
    tied = [(c, r) for c, r in ranked if r[0] <= excess + rtol and r[1] <= level * (1.0 + rtol)]
    return max(tied, key=lambda cr: (getattr(cr[0][1], "gain").tick, -cr[1][0], -cr[1][1]))[0]


def lmi_blocks(Q: np.ndarray, R: np.ndarray, T: np.ndarray, A: np.ndarray, B: np.ndarray,
               e_hat: np.ndarray, cfg: TeacherConfig, sets: TeacherSets) -> dict[str, np.ndarray]:
    """The five LMI matrices of Theorem 1 in physical units (each must be positive definite)."""
    p = cfg.patch
    cb = sets.C / (sets.theta * sets.c)[:, None]
    db = sets.D / sets.d[:, None]
    a_coef = p.alpha - (1.0 + 1.0 / p.gamma) * p.kappa
    n, m = Q.shape[0], R.shape[0]
    acl_q = A @ Q + B @ R
    schur = np.empty((n + m, n + m))
    schur[:n, :n], schur[:n, n:], schur[n:, :n], schur[n:, n:] = Q, R.T, R, T
    out = {"schur": schur, "patch_box": np.eye(len(sets.c)) - cb @ Q @ cb.T,
           "action_box": np.eye(len(sets.d)) - db @ T @ db.T}
    if cfg.lmi.containment == "paper":
        out["containment"] = Q - n * np.diag(e_hat ** 2)
    else:
        cont = np.empty((n + 1, n + 1))
        cont[0, 0], cont[0, 1:], cont[1:, 0], cont[1:, 1:] = 1.0, e_hat, e_hat, Q
        out["containment"] = cont
    dec = np.empty((2 * n, 2 * n))
    dec[:n, :n], dec[:n, n:], dec[n:, :n], dec[n:, n:] = a_coef * Q, acl_q.T, acl_q, Q / (1.0 + p.gamma)
    out["decrease"] = dec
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
                e_star: np.ndarray, tau: int, cfg: TeacherConfig, sets: TeacherSets) -> tuple[bool, bool, float]:
    """Definition 2 over ``tau`` steps from ``e^(k)``: (nominal, robust, worst nominal ``|C e| / c``).

    *nominal*: the closed loop of the error itself, ``e+ = A e + B F (e - e*)``, i.e.
    ``x+ = (A + B F) x + (A - I) e*`` for ``x = e - e*`` (the last term is 0 for a rest-point centre):
    ``e* + x_j`` in S for ``j = 1..tau``, ``F x_j`` in A for ``j = 0..tau-1``, ``e* + x_tau`` in L.
    *robust*: the same for every trajectory the mismatch of Assumption 1 allows
    (``|h(x)|_P <= sqrt(kappa) |x|_P``): step ``j`` lies in the nominal point plus a P-ball of radius
    ``delta_j`` (``delta_{j+1} = rho delta_j + sqrt(kappa) |x^_j|_P``, ``rho = |A + B F|_P``) and in the
    sublevel set ``V <= alpha^j V(k)`` that LMI 5 guarantees; each row takes the smaller bound. With
    ``lmi.mismatch = "actuated"`` the mismatch is an acceleration error (``h`` in the range of ``B``) and
    each row of the tube is bounded through ``C (A + B F)^m B`` instead of the whole P-ball.
    Actions stay in A over the whole certified ellipsoid by LMIs 1 and 3 (checked there).
    """
    tau = max(int(tau), 1)
    acl = A + B @ F
    g = np.linalg.cholesky(0.5 * (Q + Q.T))                      # Q = G G', |x|_P = |G^-1 x|
    ginv = np.linalg.inv(g)
    rho = float(np.linalg.norm(ginv @ acl @ g, 2))
    actuated = cfg.lmi.mismatch == "actuated"
    p = len(sets.c)
    xs = np.empty((tau + 1, STATE_DIM))
    xs[0] = e_hat
    drift = A @ e_star - e_star                                   # 0 when e* is a rest point of A
    zs = np.empty((tau, p, STATE_DIM)) if actuated else None
    z = sets.C
    for j in range(tau):
        xs[j + 1] = acl @ xs[j] + drift
        if zs is not None:
            zs[j] = z
            z = z @ acl
    ce = sets.C @ e_star
    rows = np.abs(ce[None, :] + xs[1:] @ sets.C.T)                # (tau, p)
    bounds = np.repeat(sets.c[None, :], tau, axis=0)
    bounds[-1] = sets.eta * sets.c
    acts = np.abs(xs[:-1] @ (sets.D @ F).T)                       # (tau, q)
    nominal = bool(np.all(rows <= bounds) and np.all(acts <= sets.d[None, :]))
    worst_ratio = float(np.max(rows / sets.c[None, :]))
    # robust tube
    sq_rows = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", sets.C, Q, sets.C), 0.0))
    pn = np.sqrt(np.sum((xs @ ginv.T) ** 2, axis=1))              # |x_j|_P
    v0 = float(pn[0] ** 2)
    a = cfg.patch.alpha
    lyap_r = np.sqrt(v0 * a ** np.arange(tau + 1))                # sqrt(alpha^j V0)
    sk = math.sqrt(cfg.patch.kappa)
    delta = [0.0] * (tau + 1)                                     # |d_j|_P bound
    r = np.zeros(tau)                                             # |h_j|_P bound
    pl, ll = pn.tolist(), lyap_r.tolist()
    for j in range(tau):
        rj = sk * min(pl[j] + delta[j], ll[j])
        r[j] = rj
        delta[j + 1] = rho * delta[j] + rj
    if zs is not None:
        # h_j = B u_j: row i of d_j is sum_l (C_i Acl^(j-1-l) B) u_l, each term <= r_l sigma_i(j-1-l)
        w = B.T @ np.linalg.solve(Q, B)                           # B' P B
        winv = np.linalg.inv(0.5 * (w + w.T))
        y = zs @ B                                                # (tau, p, m)
        sig = np.sqrt(np.maximum(np.einsum("tpi,ij,tpj->tp", y, winv, y), 0.0))
        tube = np.stack([np.convolve(r, sig[:, i])[:tau] for i in range(p)], axis=1)   # (tau, p)
    else:
        tube = np.array(delta[1:])[:, None] * sq_rows[None, :]
    worst = np.minimum(rows + tube, np.abs(ce)[None, :] + lyap_r[1:, None] * sq_rows[None, :])
    robust = bool(np.all(worst <= bounds))
    return nominal, robust, worst_ratio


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
            scale = max(1.0, float(np.linalg.norm(m)))
            lam[name] = lmin if lmin > tol * scale else min(lmin, 0.0)
        lmi_ok = all(lam[k] > 0.0 for k in ("schur", "patch_box", "action_box", "decrease"))
        t_lmi = time.perf_counter() - t0
        level = float(e_hat @ np.linalg.solve(gain.Q, e_hat))
        contained = lam["containment"] > 0.0 and level < 1.0
        nominal = robust = False
        worst = math.inf
        if lmi_ok:
            nominal, robust, worst = definition2(gain.F, gain.Q, A, B, e_hat, e_star, tau_rem, cfg, sets)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        fail.elapsed_s = time.perf_counter() - t0
        return fail
    mode = cfg.lmi.certify
    d2 = True if mode == "theorem1" else (nominal if mode == "nominal" else robust)
    return CertificateCheck(lmi_ok, contained, nominal, robust, lmi_ok and contained and d2, lam, level,
                            time.perf_counter() - t0, t_lmi, worst)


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
    exact: bool = True              # the unrestricted problem (no channel decoupled by a threshold)


# --------------------------------------------------------------------------------------------
# The patch LMI, built once
# --------------------------------------------------------------------------------------------

class PatchLMI:
    """The five LMIs of Theorem 1 (+ optional Definition 2 rows) on the full 10-state problem, for Clarabel.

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
        self.B = self.model.B(np.zeros(n))
        self.Bt = (self.B * self.M[None, :]) / self.N[:, None]   # N^-1 B M (zero attitude)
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
        self._er = er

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
        self._fill_A(generic)
        mask = self.A_dense != 0.0
        if self.paper_form:
            mask[self._c4_start + self._sv4.pos[np.arange(n), np.arange(n)], self.ib] = True
        self._mask = mask
        cols, rows = np.nonzero(mask.T)                             # column-major order
        self._flat = rows * nz + cols
        csc = sp.csc_matrix((self.A_dense.ravel()[self._flat], (rows, cols)), shape=self.A_dense.shape)
        csc.sort_indices()
        self._csc = csc
        # objective: beta (or -t) - mu tr(Q~) + mu/2 (|R~|^2 + |T~|^2 + 0.01 |Q~|^2), as the reduced form
        self.q = np.zeros(nz)
        self.q[self.ib] = -1.0 if self.paper_form else 1.0
        mu = cfg.lmi.regularization
        qidx = np.arange(self.iq.start, self.iq.stop)
        self.q[qidx[self.sq.r == self.sq.c]] = -mu
        pdiag = np.full(nz, mu)
        pdiag[self.iq] = 0.01 * mu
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
        self.settings.iterative_refinement_enable = cfg.solver.iterative_refinement

    # --- per-solve data -------------------------------------------------------------------
    def _fill_A(self, s: np.ndarray) -> None:
        """Write ``A(s)`` (and ``B(s)``, which depends on s for the zoh model) into the decrease block."""
        at = (self.model.A(s) * self.N[None, :]) / self.N[:, None]          # N^-1 A N
        x = np.einsum("rb,kbc->krc", at, self._eq)                          # (55, r, c) = (A~ E_k)[r, c]
        rows = self._c5_pos.ravel()[:, None]
        self.A_dense[rows, np.arange(self.iq.start, self.iq.stop)[None, :]] = -_SQRT2 * x.reshape(self.sq.size, -1).T
        if self.model.discretization == "zoh":
            bt = (self.model.B(s) * self.M[None, :]) / self.N[:, None]
            xr = np.einsum("ab,kbc->kac", bt, self._er)                     # (60, r, c)
            self.A_dense[rows, np.arange(self.ir.start, self.ir.stop)[None, :]] = \
                -_SQRT2 * xr.reshape(self._er.shape[0], -1).T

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
              tick: int = 0, time_limit_s: float | None = None, couple_threshold: float = 0.0,
              decay: float = 1.0, split: bool = False) -> SolveResult:
        """Solve the patch for state ``s`` (its A(s)), error ``e`` and centre ``e*``; never raises.
        (``couple_threshold``, ``decay`` and ``split`` are accepted for a common signature and ignored.)"""
        t0 = time.perf_counter()
        tau_rem = self.cfg.patch.tau if tau_rem is None else tau_rem
        try:
            s = np.asarray(s, dtype=float)
            if not (np.shape(e) == s.shape == np.shape(e_star) == (STATE_DIM,)):
                return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0,
                                   detail=f"input shapes {s.shape}, {np.shape(e)}, {np.shape(e_star)}: want ({STATE_DIM},)")
            x = (np.asarray(e, dtype=float) - np.asarray(e_star, dtype=float)) / self.N
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(s))):
                return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0, detail="non-finite input")
            self._fill_A(s)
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
# The reduced form: the same LMIs after exact congruences, solved on the channels that carry state
# --------------------------------------------------------------------------------------------

class _Conic:
    """Assembles ``A z + s = b, s in K`` (Clarabel's convention) from named variable blocks."""

    def __init__(self) -> None:
        self.vars: dict[str, tuple[int, int]] = {}
        self.nz = 0
        self.blocks: list[tuple[dict[str, np.ndarray], int]] = []
        self.rows_b: list[np.ndarray] = []
        self.cones: list[tuple[str, int]] = []
        self.nrows = 0

    def var(self, name: str, size: int) -> slice:
        self.vars[name] = (self.nz, size)
        self.nz += size
        return slice(self.nz - size, self.nz)

    def _rows(self, coefs: dict[str, np.ndarray], const: np.ndarray, kind: str, dim: int) -> int:
        start = self.nrows
        self.blocks.append((coefs, len(const)))
        self.rows_b.append(np.array(const, dtype=float))
        self.cones.append((kind, dim))
        self.nrows += len(const)
        return start

    def psd(self, coefs: dict[str, np.ndarray], const: np.ndarray, delta: float) -> int:
        """``const + sum_v sum_j z_vj coefs[v][j] >= delta I`` (``coefs[v]``: (size_v, nb, nb)).

        Returns the first row of the block in ``b``."""
        nb = const.shape[0]
        if nb == 1:
            return self.nonneg({k: v[:, 0, 0][:, None] for k, v in coefs.items()}, const[0, :1] - delta)
        sv = _Svec(nb)
        return self._rows({k: sv.vec(v) for k, v in coefs.items()}, sv.vec(const - delta * np.eye(nb)), "psd", nb)

    def nonneg(self, coefs: dict[str, np.ndarray], const: np.ndarray) -> int:
        """``const + coefs[v].T z_v >= 0`` elementwise (``coefs[v]``: (size_v, L))."""
        return self._rows(coefs, np.asarray(const, dtype=float), "nonneg", len(const))

    def build(self, clarabel):  # noqa: ANN001
        a = np.zeros((self.nrows, self.nz))
        r0 = 0
        for coefs, n in self.blocks:
            for name, c in coefs.items():
                start, size = self.vars[name]
                a[r0:r0 + n, start:start + size] = -c.T
            r0 += n
        cones = [clarabel.PSDTriangleConeT(dim) if kind == "psd" else clarabel.NonnegativeConeT(dim)
                 for kind, dim in self.cones]
        return sp.csc_matrix(a), np.concatenate(self.rows_b), cones


def _attitude_basis(r: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rotation ``O`` with ``O r`` on the first axis and ``O w`` in the first two (Gram-Schmidt)."""
    vecs = [v for v in (r, w) if float(np.linalg.norm(v)) > 1e-12]
    basis: list[np.ndarray] = []
    for v in vecs + [np.eye(3)[i] for i in range(3)]:
        u = v - sum((b @ v) * b for b in basis)
        nu = float(np.linalg.norm(u))
        if nu > 1e-9:
            basis.append(u / nu)
        if len(basis) == 3:
            break
    o = np.array(basis)
    if np.linalg.det(o) < 0:
        o[2] = -o[2]
    return o


@dataclass
class _Problem:
    groups: tuple[tuple[int, ...], ...]
    A: sp.csc_matrix
    b0: np.ndarray
    cones: list
    P: sp.csc_matrix
    q: np.ndarray
    x_slots: list[tuple[int, int]]              # (row of b, canonical state index)
    d2_slots: list[tuple[int, int, str]]         # (row of b, safety row, 'i' | 'iii')
    var: list[dict[str, slice]]
    ib: int
    solver: Any = None     # its Clarabel solver, set up once (only b changes per call)


class ReducedPatchLMI:
    """Theorem 1's LMIs solved in a reduced but exactly equivalent form (the fast path).

    Exact steps, each a congruence or a symmetry of the problem (see ``docs/teacher.md``):

    1. *Attitude-free frame* (:meth:`TeacherModel.frame`): ``A(s) = S' A0 S``, ``B = S' B U``; LMIs 1, 3, 5
       are congruent, LMI 2 unchanged (no angular-velocity rows), so ``(Q0, R0, T0)`` solves the problem at
       ``A0`` iff ``(S' Q0 S, U' R0 S, U' T0 U)`` solves it at ``A(s)``.
    2. ``A0, B`` split into channels ``(h, vz | a_z)``, ``(vx | a_x)``, ``(vy | a_y)``, ``(roll|pitch|yaw, w' | a'_w)``.
    3. *Attitude symmetry* (no attitude rows in C, equal bounds on ``a_w``): a rotation of the attitude
       channels maps the problem to itself, so the attitude error can be turned onto one axis and the
       angular-velocity error into a plane: one attitude channel then carries no state.
    4. *Sign symmetry*: a channel without state can be decoupled from the rest without loss (average a
       solution with its reflection); its block is state-independent and solved once.
    5. ``T`` eliminated: LMIs 1 and 3 with diagonal ``D`` hold for some ``T`` iff
       ``[[Q, R'], [R, diag(d)^2]] > 0``; ``T = (F Q F' + diag(d)^2) / 2`` afterwards.

    The channels that carry state are solved as one coupled block (``couple_threshold`` = 0: the optimum
    of the full problem) or, with ``couple_threshold`` > 0, channels whose normalised error is smaller are
    given their own blocks (a restriction: faster, never wrong, sometimes less coverage). With ``split``
    the coupled channels form two blocks, the translational ones (h, vx, vy) and the attitude ones: no
    gain from one kind of error to the other kind of action (also a restriction; about half the solve
    time of the one block). Every result goes back to physical units at ``A(s)`` and is checked there by
    :func:`check_certificate`.

    Each block structure's problem is built once, with its Clarabel solver: in the attitude-free frame the
    constraint matrices do not depend on the state, so a solve only updates ``b`` (no new setup). Use one
    instance per thread (the teacher and its worker each make their own).
    """

    CHANNELS: tuple[tuple[int, ...], ...] = ((I_H, 6), (4,), (5,), (I_ROLL, 7), (I_PITCH, 8), (3, 9))
    ACTIONS = (2, 0, 1, 3, 4, 5)
    TRANSLATION = (0, 1, 2)      # the channels of h (with vz), vx and vy; the others are the attitude's

    @staticmethod
    def applicable(cfg: TeacherConfig) -> tuple[bool, str]:
        """Whether the reduction is exact for this configuration (else :class:`PatchLMI` is used)."""
        sets = cfg.teacher_sets()
        if cfg.lmi.containment != "schur":
            return False, "containment form 'paper' is not invariant under the frame change"
        if np.any(np.abs(sets.C[:, OMEGA]) > 0):
            return False, "a safety row has angular-velocity columns"
        for row in sets.C:
            support = set(np.flatnonzero(np.abs(row) > 0).tolist())
            if not any(support <= set(ch) for ch in ReducedPatchLMI.CHANNELS):
                return False, "a safety row spans several channels"
        if sets.D.shape != (ACTION_DIM, ACTION_DIM):
            return False, "D must have one row per input"
        dn = sets.D / sets.d[:, None]
        if np.any(np.count_nonzero(np.abs(dn) > 0, axis=1) != 1) or \
                sorted(int(np.flatnonzero(np.abs(r) > 0)[0]) for r in dn) != list(range(ACTION_DIM)):
            return False, "D must bound each input by exactly one row"
        lim = sets.action_limits()
        if not np.allclose(lim[3:], lim[3]):
            return False, "angular-acceleration bounds must be equal (rotation invariance)"
        sc = np.array(cfg.lmi.state_scale)
        if not (np.allclose(sc[OMEGA], sc[7])):
            return False, "state_scale must be equal over wx, wy, wz"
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
        self.N = np.array(cfg.lmi.state_scale, dtype=float)
        self.M = self.sets.action_limits().astype(float)
        sc = self.N
        self.attitude_symmetric = (not np.any(np.abs(self.sets.C[:, 1:4]) > 0)) and bool(np.allclose(sc[1:4], sc[1]))
        self.rows_of = []
        for states in self.CHANNELS:
            self.rows_of.append(tuple(i for i, row in enumerate(self.sets.C)
                                      if set(np.flatnonzero(np.abs(row) > 0).tolist()) <= set(states)))
        self._cache: dict[tuple[tuple[tuple[int, ...], ...], float], _Problem] = {}
        self._zero: dict[int, tuple[np.ndarray, np.ndarray] | None] = {}
        st = clarabel.DefaultSettings()
        st.verbose = False
        st.max_iter = cfg.solver.max_iter
        st.tol_gap_abs = cfg.solver.tol_gap
        st.tol_gap_rel = cfg.solver.tol_gap
        st.tol_feas = cfg.solver.tol_feas
        st.presolve_enable = False
        st.chordal_decomposition_enable = False
        st.iterative_refinement_enable = cfg.solver.iterative_refinement
        st.max_threads = 1
        self.settings = st

    # --- problem construction (cached per grouping) ----------------------------------------
    def _channel_model(self, ch: int) -> tuple[np.ndarray, np.ndarray]:
        """Normalised (A_b, B_b) of one channel in the attitude-free frame."""
        states = self.CHANNELS[ch]
        T = self.model.period
        n_b = self.N[list(states)]
        m_b = self.M[self.ACTIONS[ch]]
        a = np.eye(len(states))
        b = np.zeros((len(states), 1))
        if len(states) == 2:
            a[0, 1] = T * n_b[1] / n_b[0]
            b[1, 0] = T * m_b / n_b[1]
            if self.model.discretization == "zoh":
                b[0, 0] = 0.5 * T * T * m_b / n_b[0]
        else:
            b[0, 0] = T * m_b / n_b[0]
        return a, b

    def _decay(self, decay: float) -> tuple[float, float]:
        """LMI 5's coefficients for alpha' = decay * alpha (gamma re-optimised when decay < 1)."""
        pc = self.cfg.patch
        if decay >= 1.0:
            alpha, gamma = pc.alpha, pc.gamma
        else:
            alpha = pc.alpha * decay
            gamma = best_gamma(alpha, pc.kappa)
        return alpha - (1.0 + 1.0 / gamma) * pc.kappa, 1.0 / (1.0 + gamma)

    def _build(self, groups: tuple[tuple[int, ...], ...], decay: float = 1.0) -> _Problem:
        lc = self.cfg.lmi
        a_coef, b_coef = self._decay(decay)
        delta = lc.margin
        mu = lc.regularization
        cb_full = self.sets.C / (self.sets.theta * self.sets.c)[:, None]
        cp = _Conic()
        x_slots: list[tuple[int, int]] = []
        d2_slots: list[tuple[int, int, str]] = []
        var: list[dict[str, slice]] = []
        beta_terms: dict[str, np.ndarray] = {}
        for gi, group in enumerate(groups):
            states = [s for ch in group for s in self.CHANNELS[ch]]
            n, m = len(states), len(group)
            a_g = np.zeros((n, n))
            b_g = np.zeros((n, m))
            o = 0
            for j, ch in enumerate(group):
                a_b, b_b = self._channel_model(ch)
                k = len(self.CHANNELS[ch])
                a_g[o:o + k, o:o + k] = a_b
                b_g[o:o + k, j] = b_b[:, 0]
                o += k
            sq = _Svec(n)
            vq, vr, vb = cp.var(f"q{gi}", sq.size), cp.var(f"r{gi}", m * n), cp.var(f"b{gi}", 1)
            var.append({"q": vq, "r": vr, "b": vb})
            eq = sq.basis()
            er = np.zeros((m * n, m, n))
            er[np.arange(m * n), np.arange(m * n) // n, np.arange(m * n) % n] = 1.0
            # LMIs 1 + 3 with T eliminated: [[Q, R'], [R, I]] >= delta (inputs normalised by their bounds)
            c_q = np.zeros((sq.size, n + m, n + m))
            c_q[:, :n, :n] = eq
            c_r = np.zeros((m * n, n + m, n + m))
            c_r[:, n:, :n] = er
            c_r[:, :n, n:] = er.transpose(0, 2, 1)
            const = np.zeros((n + m, n + m))
            const[n:, n:] = np.eye(m)
            cp.psd({f"q{gi}": c_q, f"r{gi}": c_r}, const, delta)
            # LMI 2: patch box rows living in this group
            rows = [i for ch in group for i in self.rows_of[ch]]
            if rows:
                cbn = cb_full[rows][:, states] * self.N[states][None, :]
                cp.psd({f"q{gi}": -np.einsum("ia,kab,jb->kij", cbn, eq, cbn)}, np.eye(len(rows)), delta)
            # LMI 4: [[beta_g, x'], [x, Q]] >= 0
            c4q = np.zeros((sq.size, n + 1, n + 1))
            c4q[:, 1:, 1:] = eq
            c4b = np.zeros((1, n + 1, n + 1))
            c4b[0, 0, 0] = 1.0
            start = cp.psd({f"q{gi}": c4q, f"b{gi}": c4b}, np.zeros((n + 1, n + 1)), 0.0)
            sv4 = _Svec(n + 1)
            x_slots += [(start + int(sv4.pos[0, 1 + j]), st_) for j, st_ in enumerate(states)]
            # LMI 5: [[a Q, (A Q + B R)'], [A Q + B R, b Q]] >= delta
            aq = np.einsum("ab,kbc->kac", a_g, eq)
            c5q = np.zeros((sq.size, 2 * n, 2 * n))
            c5q[:, :n, :n] = a_coef * eq
            c5q[:, n:, n:] = b_coef * eq
            c5q[:, n:, :n] = aq
            c5q[:, :n, n:] = aq.transpose(0, 2, 1)
            br = np.einsum("ab,kbc->kac", b_g, er)
            c5r = np.zeros((m * n, 2 * n, 2 * n))
            c5r[:, n:, :n] = br
            c5r[:, :n, n:] = br.transpose(0, 2, 1)
            cp.psd({f"q{gi}": c5q, f"r{gi}": c5r}, np.zeros((2 * n, 2 * n)), delta)
            # optional Definition 2 rows: r_i^2 - c_i' Q c_i >= 0
            if lc.definition2_rows:
                for i in rows:
                    cn = self.sets.C[i, states] * self.N[states]
                    quad = np.einsum("a,kab,b->k", cn, eq, cn)[:, None]
                    for kind in ("i", "iii"):
                        d2_slots.append((cp.nonneg({f"q{gi}": -quad}, np.zeros(1)), i, kind))
            beta_terms[f"b{gi}"] = -np.ones((1, 1))
        vbeta = cp.var("beta", 1)
        beta_terms["beta"] = np.ones((1, 1))
        cp.nonneg(beta_terms, np.zeros(1))
        a_mat, b0, cones = cp.build(self._clarabel)
        q = np.zeros(cp.nz)
        q[vbeta.start] = 1.0
        pdiag = np.zeros(cp.nz)
        for gi, group in enumerate(groups):
            n = sum(len(self.CHANNELS[ch]) for ch in group)
            sq = _Svec(n)
            qs = np.arange(var[gi]["q"].start, var[gi]["q"].stop)
            q[qs[sq.r == sq.c]] = -mu                      # ties: the largest ellipsoid
            pdiag[qs] = 0.01 * mu                          # ... strictly convex, so unique
            pdiag[var[gi]["r"]] = mu                       # ... and the smallest gain
        return _Problem(groups, a_mat, b0, cones, sp.diags(pdiag).tocsc(), q, x_slots, d2_slots, var, vbeta.start)

    def _problem(self, groups: tuple[tuple[int, ...], ...], decay: float = 1.0) -> _Problem:
        key = (groups, decay)
        prob = self._cache.get(key)
        if prob is None:
            prob = self._cache[key] = self._build(groups, decay)
        return prob

    def _run(self, prob: _Problem, x: np.ndarray, e_star: np.ndarray, tau_rem: int,
             time_limit_s: float) -> tuple[str, np.ndarray | None, float, int, str]:
        b = prob.b0.copy()
        for idx, st_ in prob.x_slots:
            b[idx] = _SQRT2 * x[st_]
        if prob.d2_slots:
            r_i, r_iii = definition2_bounds(e_star, tau_rem, self.cfg, self.sets)
            if np.any(r_i <= 0.0) or np.any(r_iii <= 0.0):
                return "infeasible", None, 0.0, 0, "Definition 2 impossible: |C e*| >= eta c"
            for idx, i, kind in prob.d2_slots:
                b[idx] = (r_i[i] if kind == "i" else r_iii[i]) ** 2
        self.settings.time_limit = float(time_limit_s)
        if prob.solver is None:
            # set up once on the state-free b0 (equilibration and the KKT structure kept; data updates need
            # presolve and chordal decomposition off, as set in __init__), then every solve updates b alone:
            # a state's gain does not depend on which states were solved before it
            prob.solver = self._clarabel.DefaultSolver(prob.P, prob.q, prob.A, prob.b0, prob.cones, self.settings)
        prob.solver.update(b=b, settings=self.settings)
        sol = prob.solver.solve()
        status = str(sol.status)
        z = np.asarray(sol.x)
        kind = ("infeasible" if "Infeasible" in status else "timeout" if status == "MaxTime"
                else "solved" if status in ("Solved", "AlmostSolved") and np.all(np.isfinite(z)) else "numerical")
        return kind, (z if kind == "solved" else None), float(sol.solve_time), int(sol.iterations), status

    def _zero_block(self, ch: int) -> tuple[np.ndarray, np.ndarray] | None:
        """State-independent (Q~_b, R~_b) of a channel that carries no state (solved once)."""
        if ch not in self._zero:
            prob = self._problem(((ch,),))
            kind, z, *_ = self._run(prob, np.zeros(STATE_DIM), np.zeros(STATE_DIM), self.cfg.patch.tau, 10.0)
            if z is None:
                self._zero[ch] = None
            else:
                n = len(self.CHANNELS[ch])
                self._zero[ch] = (_Svec(n).mat(z[prob.var[0]["q"]]), z[prob.var[0]["r"]].reshape(1, n))
        return self._zero[ch]

    # --- the solve -------------------------------------------------------------------------
    def _reduced(self, s: np.ndarray, e_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x, o, S, U)``: ``e^`` in the attitude-free frame (``S``, ``U`` of :meth:`TeacherModel.frame`),
        normalised by the state scale and turned by the attitude basis ``o`` (3 x 3)."""
        big_s, big_u = self.model.frame(s)
        x = (big_s @ e_hat) / self.N
        o = np.eye(3)
        if self.attitude_symmetric:
            o = _attitude_basis(x[1:4], x[7:10])
            x[1:4] = o @ x[1:4]
            x[7:10] = o @ x[7:10]
        return x, o, big_s, big_u

    def _groups(self, x: np.ndarray, couple_threshold: float, split: bool) -> tuple[tuple[tuple[int, ...], ...], list[int]]:
        """(the blocks of channels solved together, the channels that carry no state) for ``x``."""
        norms = [float(np.linalg.norm(x[list(st_)])) for st_ in self.CHANNELS]
        carry = [ch for ch in range(len(self.CHANNELS))
                 if norms[ch] > 1e-12 or (self.cfg.lmi.definition2_rows and self.rows_of[ch])]
        coupled = tuple(ch for ch in carry if norms[ch] >= couple_threshold)
        kinds = ((tuple(ch for ch in coupled if ch in self.TRANSLATION),
                  tuple(ch for ch in coupled if ch not in self.TRANSLATION)) if split else (coupled,))
        singles = tuple((ch,) for ch in carry if ch not in coupled)
        return tuple(k for k in kinds if k) + singles, [ch for ch in range(len(self.CHANNELS)) if ch not in carry]

    def stage_blocks(self, s: np.ndarray, e: np.ndarray, e_star: np.ndarray,
                     stages: Iterable[tuple[float, bool]]) -> dict[tuple[float, bool], tuple[tuple[int, ...], ...]]:
        """For each ``(couple_threshold, split)``, the blocks :meth:`solve` would solve (none for input it
        would reject): two stages with the same blocks solve the same problem. Never raises."""
        try:
            e_hat = np.asarray(e, dtype=float) - np.asarray(e_star, dtype=float)
            s = np.asarray(s, dtype=float)
            if e_hat.shape != (STATE_DIM,) or not (np.all(np.isfinite(e_hat)) and np.all(np.isfinite(s))):
                return {}
            x = self._reduced(s, e_hat)[0]
            return {(thr, split): self._groups(x, thr, split)[0] for thr, split in set(stages)}
        except Exception:  # noqa: BLE001 - solve_patch must not raise; each stage's solve reports the error
            return {}

    def solve(self, s: np.ndarray, e: np.ndarray, e_star: np.ndarray, tau_rem: int | None = None,
              tick: int = 0, time_limit_s: float | None = None, couple_threshold: float = 0.0,
              decay: float = 1.0, split: bool = False) -> SolveResult:
        """Solve the patch for state ``s`` (its ``A(s)``), error ``e`` and centre ``e*``; never raises.

        ``decay`` < 1 asks LMI 5 for the faster decay ``decay * alpha`` (stronger than the profile's LMI 5,
        so the gain still satisfies it): firmer gains, for states that need a fast first step. ``split``:
        translation and attitude in separate blocks (see the class docstring)."""
        t0 = time.perf_counter()
        tau_rem = self.cfg.patch.tau if tau_rem is None else tau_rem
        limit = float(time_limit_s if time_limit_s is not None else self.cfg.solver.time_limit_s)
        try:
            s = np.asarray(s, dtype=float)
            e_star = np.asarray(e_star, dtype=float)
            if not (np.shape(e) == s.shape == e_star.shape == (STATE_DIM,)):
                return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0,
                                   detail=f"input shapes {np.shape(s)}, {np.shape(e)}, {e_star.shape}: want ({STATE_DIM},)")
            e_hat = np.asarray(e, dtype=float) - e_star
            if not (np.all(np.isfinite(e_hat)) and np.all(np.isfinite(s)) and np.all(np.isfinite(e_star))):
                return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0, detail="non-finite input")
            x, o, big_s, big_u = self._reduced(s, e_hat)
            groups, zero = self._groups(x, couple_threshold, split)
            exact = len(groups) <= 1
            q0 = np.zeros((STATE_DIM, STATE_DIM))
            r0 = np.zeros((ACTION_DIM, STATE_DIM))
            solver_time, iters, status, beta = 0.0, 0, "Solved", 0.0
            if groups:
                if self._decay(decay)[0] <= 0.0:
                    return SolveResult("infeasible", None, math.inf, time.perf_counter() - t0, 0.0,
                                       detail="alpha - (1 + 1/gamma) kappa <= 0")
                prob = self._problem(groups, decay)
                kind, z, solver_time, iters, status = self._run(prob, x, e_star, tau_rem, limit)
                if z is None:
                    return SolveResult(kind, None, math.inf, time.perf_counter() - t0, solver_time, iters, status)
                for gi, group in enumerate(groups):
                    states = [st_ for ch in group for st_ in self.CHANNELS[ch]]
                    acts = [self.ACTIONS[ch] for ch in group]
                    q0[np.ix_(states, states)] = _Svec(len(states)).mat(z[prob.var[gi]["q"]])
                    r0[np.ix_(acts, states)] = z[prob.var[gi]["r"]].reshape(len(acts), len(states))
                beta = float(z[prob.ib])
            for ch in zero:
                blk = self._zero_block(ch)
                if blk is None:
                    return SolveResult("infeasible", None, math.inf, time.perf_counter() - t0, solver_time, iters,
                                       f"channel {ch} has no solution")
                states = list(self.CHANNELS[ch])
                q0[np.ix_(states, states)] = blk[0]
                r0[np.ix_([self.ACTIONS[ch]], states)] = blk[1]
            # undo the attitude rotation, the normalisation and the frame change
            rot = np.eye(STATE_DIM)
            rot[1:4, 1:4] = o
            rot[7:10, 7:10] = o
            rot_u = np.eye(ACTION_DIM)
            rot_u[3:6, 3:6] = o
            q_can = rot.T @ (self.N[:, None] * q0 * self.N[None, :]) @ rot
            r_can = rot_u.T @ (self.M[:, None] * r0 * self.N[None, :]) @ rot
            Q = big_s.T @ q_can @ big_s
            R = big_u.T @ r_can @ big_s
            Q = 0.5 * (Q + Q.T)
            F = np.linalg.solve(Q, R.T).T
            lim2 = np.diag(self.M ** 2)
            Tm = 0.5 * (F @ Q @ F.T + lim2)
            gain = Gain(Q=Q, R=R, T=0.5 * (Tm + Tm.T), s=s.copy(), tick=tick, beta=beta)
        except Exception as err:  # noqa: BLE001 - the control path must never see an exception
            return SolveResult("error", None, math.inf, time.perf_counter() - t0, 0.0, detail=repr(err))
        return SolveResult("solved", gain, beta, time.perf_counter() - t0, solver_time, iters, status, exact=exact)


def make_solver(cfg: TeacherConfig) -> "ReducedPatchLMI | PatchLMI":
    """The exact reduced problem where it applies (fast), else the full 10-state problem."""
    ok, _ = ReducedPatchLMI.applicable(cfg)
    return ReducedPatchLMI(cfg) if ok else PatchLMI(cfg)


@dataclass
class PatchOutcome:
    """A solve through the cascade, with the check of its gain at the state it was solved for."""

    result: SolveResult
    check: CertificateCheck | None
    stage: int                      # cascade stage that produced it
    elapsed_s: float                # all stages, solves and checks


UNTIMED_LIMIT_S = 10.0   # solver time limit when wall-clock budgets are off (only a runaway solve hits it)


def solve_patch(solver: "ReducedPatchLMI | PatchLMI", cfg: TeacherConfig, s: np.ndarray, e: np.ndarray,
                e_star: np.ndarray, tau_rem: int, tick: int = 0, budget_s: float | None = None) -> PatchOutcome:
    """Solve in stages and check each gain at ``A(s)``; stop at the first certified one.

    Stages: for each coupling threshold of ``cfg.solver.couple_cascade`` (restricted and fast first, the
    exact problem last; a threshold in ``cfg.solver.split_cascade`` first with translation and attitude
    as separate blocks), each ``decay`` of ``cfg.solver.decay_cascade`` (1 = the profile's alpha;
    smaller = a faster decay, i.e. firmer gains, which Definition 2 needs near S's boundary). A stage
    whose blocks an earlier stage already solved at that decay is skipped.
    Returns the certified outcome, else the LMI-verified one of best :meth:`CertificateCheck.rank`,
    else the last.
    Never raises; honours ``budget_s``."""
    t0 = time.perf_counter()
    model, sets = cfg.teacher_model(), cfg.teacher_sets()
    budget = cfg.solver.time_limit_s if budget_s is None else budget_s
    timed = cfg.solver.wall_clock_budgets
    if isinstance(solver, ReducedPatchLMI):
        stages = [(thr, split, dec) for thr in cfg.solver.couple_cascade
                  for split in ((True, False) if thr in cfg.solver.split_cascade else (False,))
                  for dec in cfg.solver.decay_cascade]
        blocks = solver.stage_blocks(s, e, e_star, [(thr, split) for thr, split, _ in stages])
    else:
        stages = [(0.0, False, 1.0)]
        blocks = {}
    best: PatchOutcome | None = None
    last: PatchOutcome | None = None
    exact_done: set[float] = set()
    no_room: set[tuple[float, bool]] = set()      # stages whose ellipsoid cannot contain the state
    solved: set[tuple[object, float]] = set()     # (blocks, decay) already solved
    stage_cost = 0.0
    for i, (thr, split, dec) in enumerate(stages):
        key = (blocks.get((thr, split), (thr, split)), dec)
        if dec in exact_done or (thr, split) in no_room or key in solved:
            continue
        left = budget - (time.perf_counter() - t0) if timed else UNTIMED_LIMIT_S
        if timed and (left <= 0.0 or (i > 0 and left < stage_cost)):
            if last is not None:                  # report what the stages found (a gain, or why none)
                break
            res = SolveResult("timeout", None, math.inf, 0.0, 0.0, detail="budget spent")
            last = PatchOutcome(res, None, i, time.perf_counter() - t0)
            break
        t_stage = time.perf_counter()
        try:
            res = solver.solve(s, e, e_star, tau_rem, tick, time_limit_s=left, couple_threshold=thr, decay=dec,
                               split=split)
        except Exception as err:  # noqa: BLE001 - a solver must not take the control path down
            res = SolveResult("error", None, math.inf, time.perf_counter() - t_stage, 0.0, detail=repr(err))
        solved.add(key)
        chk = None
        if res.gain is not None:
            chk = check_certificate(res.gain, model.A(s), model.B(s), e, e_star, tau_rem, cfg, sets)
        last = PatchOutcome(res, chk, i, time.perf_counter() - t0)
        stage_cost = time.perf_counter() - t_stage
        if chk is not None and chk.certified:
            return last
        if chk is not None and chk.lmi_ok and (best is None or best.check is None or chk.rank() < best.check.rank()):
            best = last
        if res.exact:
            exact_done.add(dec)                   # the exact problem at this decay was solved
        if res.gain is not None and res.beta >= 1.0 - cfg.lmi.containment_margin:
            no_room.add((thr, split))             # a faster decay only shrinks the feasible set: skip it
            if res.exact:
                break
    out = best or last or PatchOutcome(SolveResult("error", None, math.inf, 0.0, 0.0, detail="no stage"), None, 0, 0.0)
    out.elapsed_s = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------------------------
# The solve-ahead worker
# --------------------------------------------------------------------------------------------

@dataclass
class _Request:
    kind: str                    # "ahead" (a trigger that may come) | "adopt" (the active, uncertified patch)
    tick: int
    s: np.ndarray
    e: np.ndarray
    e_star: np.ndarray
    tau_rem: int
    pid: int = 0
    time_limit_s: float = 0.1


def _worker_process_main(cfg: TeacherConfig, conn) -> None:  # noqa: ANN001 - multiprocessing connection
    """Child process: latest request wins; one result per solved request."""
    solver = make_solver(cfg)
    while True:
        try:
            req = conn.recv()
            while conn.poll():
                req = conn.recv()
        except (EOFError, OSError):
            return
        if req is None:
            return
        res = solve_patch(solver, cfg, req.s, req.e, req.e_star, req.tau_rem, req.tick, req.time_limit_s)
        try:
            conn.send((req, res))
        except (BrokenPipeError, OSError):
            return


class SolveAheadWorker:
    """Keeps solving patches away from the control path; the latest request replaces a waiting one.

    ``mode``: ``thread`` (background thread), ``process`` (child process: no GIL contention),
    ``inline`` (solved inside :meth:`submit`: deterministic, for tests and fast loops) or ``off``.
    :meth:`poll` never blocks.
    """

    def __init__(self, cfg: TeacherConfig, mode: str) -> None:
        self.mode = mode
        self.cfg = cfg
        self._results: list[tuple[_Request, PatchOutcome]] = []
        self._lock = threading.Lock()
        self._pending: _Request | None = None
        self.busy = False
        self._closed = False
        if mode == "inline":
            self._solver = make_solver(cfg)
        elif mode == "thread":
            self._solver = make_solver(cfg)
            self._cv = threading.Condition(self._lock)
            self._thread = threading.Thread(target=self._run_thread, name="rtl-teacher-worker", daemon=True)
            self._thread.start()
        elif mode == "process":
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            self._conn, child = ctx.Pipe()
            self._proc = ctx.Process(target=_worker_process_main, args=(cfg, child), daemon=True,
                                     name="rtl-teacher-worker")
            self._proc.start()
            self._in_flight = 0

    def submit(self, req: _Request) -> None:
        if self._closed or self.mode == "off":
            return
        if self.mode == "inline":
            self._results.append((req, solve_patch(self._solver, self.cfg, req.s, req.e, req.e_star, req.tau_rem,
                                                   req.tick, req.time_limit_s)))
        elif self.mode == "thread":
            with self._cv:
                self._pending = req
                self._cv.notify()
        elif self.mode == "process":
            try:
                self._conn.send(req)
                self._in_flight += 1
            except (BrokenPipeError, OSError):
                self._closed = True

    def _run_thread(self) -> None:
        while True:
            with self._cv:
                while self._pending is None and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                req, self._pending = self._pending, None
                self.busy = True
            res = solve_patch(self._solver, self.cfg, req.s, req.e, req.e_star, req.tau_rem, req.tick,
                              req.time_limit_s)
            with self._cv:
                self._results.append((req, res))
                self.busy = False

    @property
    def idle(self) -> bool:
        """No request waiting or being solved."""
        if self.mode == "thread":
            with self._lock:
                return self._pending is None and not self.busy
        if self.mode == "process":
            return self._in_flight <= 0
        return True

    def poll(self) -> list[tuple[_Request, PatchOutcome]]:
        if self.mode == "process" and not self._closed:
            try:
                while self._conn.poll():
                    self._results.append(self._conn.recv())
                    self._in_flight = 0          # requests are coalesced: any result means caught up
            except (EOFError, OSError):
                self._closed = True
        with self._lock:
            out, self._results = self._results, []
        return out

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.mode == "thread":
            with self._cv:
                self._cv.notify_all()
            self._thread.join(timeout=2.0)
        elif self.mode == "process":
            try:
                self._conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            self._proc.join(timeout=2.0)
            if self._proc.is_alive():
                self._proc.terminate()
            self._conn.close()


# --------------------------------------------------------------------------------------------
# The teacher
# --------------------------------------------------------------------------------------------

@dataclass
class _Patch:
    pid: int
    start: int
    end: int
    e_star: np.ndarray
    gain: Gain | None
    F: np.ndarray | None
    P: np.ndarray | None
    certified: bool
    robust: bool
    level: str
    reason: str
    acted: bool = False
    adopt_pending: bool = False
    void: bool = False           # the state left the certified gain's ellipsoid or S (Teacher._void)
    checked_at: int = 0          # the tick of the state the acting gain was certified at (start or adoption)


LEVELS = ("solve", "presolved", "last_verified", "default", "adopted")


class Teacher:
    """HA-Teacher: certified real-time patches with a fallback chain; never raises in the control path.

    Per tick call :meth:`step` (``e = s - s_d``, ``s``, tick) and act on :attr:`TeacherAction.action`:
    it runs the same :class:`~rtl_locomotion.coordinator.PatchSchedule` as the coordinator, starts a
    patch at a trigger (:meth:`on_trigger`), returns ``F_k (e - e*)`` inside a patch and, outside one, the
    action of a patch that would start now (what a replaced student gets). :meth:`observe` feeds the
    solve-ahead worker (``step`` does it last unless ``feed=False``). :meth:`close` stops the worker.

    At a trigger the gain is chosen in this order, each candidate checked at the actual ``A(s(k))``,
    ``e(k)`` by :func:`check_certificate`: a solve for this very state within ``solver.trigger_budget_s``
    (age 0); the worker's latest patch carried to this attitude; the last verified gain; the verified
    default gain. The first that certifies acts. If none does, the LMI-verified candidate whose
    ellipsoid comes closest to containing the state acts *uncertified* (the worker then solves the
    exact problem in the background and the patch adopts it as soon as it certifies the current
    state); with no verified gain at all, a conservative stand-still action. Every case is counted.
    """

    def __init__(self, cfg: TeacherConfig | None = None) -> None:
        from rtl_locomotion.coordinator import PatchSchedule  # solver-free module; import here avoids a cycle

        self.cfg = cfg or load_teacher_config()
        self.model = self.cfg.teacher_model()
        self.sets = self.cfg.teacher_sets()
        self.tau = int(self.cfg.patch.tau)
        self.schedule = PatchSchedule.from_config(self.cfg)
        self.counters: Counter[str] = Counter()
        self.first_action_ages: list[int] = []
        self.first_actions: list[tuple[int, bool, str]] = []     # (gain age, certified, level) per patch
        self.trigger_solve_times: list[float] = []
        self.check_times: list[float] = []
        self.startup_warning = ""
        self._solver = make_solver(self.cfg)
        self.default_gain = self._make_default()
        self.last_verified: Gain | None = None
        self.at_hand: Gain | None = None
        self._patch: _Patch | None = None
        self._pid = 0
        self._e_prev: np.ndarray | None = None
        self._tick = 0
        self.worker = SolveAheadWorker(self.cfg, self.cfg.worker.mode)

    # --- helpers ---------------------------------------------------------------------------
    def _make_default(self) -> Gain | None:
        """The verified default gain: the largest certified ellipsoid of each channel (state 0)."""
        z = np.zeros(STATE_DIM)
        res = self._solver.solve(z, z, z, self.tau, tick=-1, time_limit_s=10.0)
        if res.gain is None:
            self.startup_warning = f"no default gain ({res.status}: {res.detail})"
            log.warning("HA-Teacher: %s; fallbacks end at the stand-still action", self.startup_warning)
            return None
        chk = check_certificate(res.gain, self.model.A(z), self.model.B(z), z, z, self.tau, self.cfg, self.sets)
        if not chk.lmi_ok:
            self.startup_warning = f"default gain failed its check ({chk.failed()})"
            log.warning("HA-Teacher: %s", self.startup_warning)
            return None
        res.gain.origin = "default"
        return res.gain

    def _check(self, gain: Gain, e: np.ndarray, s: np.ndarray, e_star: np.ndarray, tau_rem: int) -> CertificateCheck:
        carried = gain.carried_to(self.model, s) if self.model.rotate else gain
        chk = check_certificate(carried, self.model.A(s), self.model.B(s), e, e_star, tau_rem, self.cfg, self.sets)
        self.check_times.append(chk.elapsed_s)
        if len(self.check_times) > 10000:
            del self.check_times[:5000]
        chk.gain = carried  # type: ignore[attr-defined]
        return chk

    def centre(self, e: np.ndarray) -> np.ndarray:
        """The patch centre ``e*`` for a patch starting at ``e`` (see :meth:`TeacherSets.patch_centre`)."""
        return self.sets.patch_centre(e, self.cfg.patch.chi, self.cfg.patch.centre == "rest")

    def standstill(self, e: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Conservative stand-still: hold height and attitude, stop moving (clipped into A;
        :func:`rtl_locomotion.teacher_model.standstill_action`)."""
        return standstill_action(e, s, self.cfg.standstill, self.sets)

    # --- public API ------------------------------------------------------------------------
    def step(self, e: np.ndarray, s: np.ndarray, tick: int, feed: bool = True,
             defer_standby: bool = False) -> TeacherAction | Callable[[], TeacherAction]:
        """Schedule, trigger and act for one tick (see the class docstring). Never raises.

        ``defer_standby`` (the fast loop): with no patch active, return a function that computes the
        standby candidate instead of computing it (about 1 ms of certificate checks), so that it is
        computed only on the ticks where the coordinator applies it. Call it before the next
        :meth:`step` or :meth:`reset`: it reads the gains at hand, which only those change (a
        finished background solve is taken in at the start of a step, not by :meth:`observe`).
        """
        try:
            e = np.asarray(e, dtype=float).reshape(-1)
            s = np.asarray(s, dtype=float).reshape(-1)
            self._tick = int(tick)
            valid = e.shape == (STATE_DIM,) and s.shape == (STATE_DIM,) and bool(np.all(np.isfinite(e))
                                                                                 and np.all(np.isfinite(s)))
            self._poll(e, s, tick, valid)
            ev = self.schedule.update(tick, e if e.shape == (STATE_DIM,) else np.full(STATE_DIM, np.nan))
            if not valid:
                self.counters["invalid_state"] += 1
                return self._standstill_action(e, s, tick, "state_invalid")
            if ev.new_patch:
                self.on_trigger(e, s, tick, ev.reason)
            elif ev.mode != "teacher" and self._patch is not None:
                self._patch = None
            if defer_standby and self._patch is None:
                out: TeacherAction | Callable[[], TeacherAction] = functools.partial(self._safe_standby, e, s, tick)
            else:
                out = self.act(e, s, tick)
            if feed:
                self.observe(e, s, tick)
            return out
        except Exception as err:  # noqa: BLE001 - never an exception in the control path
            return self._failed(err, e, s, tick, "step")

    def on_trigger(self, e: np.ndarray, s: np.ndarray, tick: int, reason: str = "trigger") -> None:
        """Start a patch at this tick: centre ``e* = chi e(k)``, gain by the chain in the class docstring."""
        cfg = self.cfg
        e = np.asarray(e, dtype=float)
        s = np.asarray(s, dtype=float)
        e_star = self.centre(e)
        self._pid += 1
        self.counters["triggers"] += 1
        cands: list[tuple[str, CertificateCheck]] = []
        chosen: tuple[str, CertificateCheck] | None = None
        budget = cfg.solver.trigger_budget_s
        if budget > 0.0:
            out = solve_patch(self._solver, cfg, s, e, e_star, self.tau, tick, budget)
            res = out.result
            self.trigger_solve_times.append(out.elapsed_s)
            self.counters[f"trigger_solve_{res.status}"] += 1
            if res.gain is not None and out.check is not None:
                chk = out.check
                chk.gain = res.gain  # type: ignore[attr-defined]
                cands.append(("solve", chk))
                self.counters["trigger_solve_verified" if chk.lmi_ok else "trigger_solve_unverified"] += 1
                if chk.certified:
                    chosen = cands[-1]
        for level, gain in (("presolved", self.at_hand), ("last_verified", self.last_verified),
                            ("default", self.default_gain)):
            if chosen is not None:
                break
            if gain is None:
                continue
            chk = self._check(gain, e, s, e_star, self.tau)
            cands.append((level, chk))
            if chk.certified:
                chosen = cands[-1]
        if chosen is not None:
            level, chk = chosen
            certified = True
        else:
            verified = [c for c in cands if c[1].lmi_ok]
            if verified:
                level0, chk = freshest_of_best(verified, cfg.solver.rank_tolerance)
                level = f"best_uncertified:{level0}"
            else:
                level, chk = "standstill", None  # type: ignore[assignment]
            certified = False
        gain = getattr(chk, "gain", None) if chk is not None else None
        if gain is not None:
            gain = Gain(Q=gain.Q, R=gain.R, T=gain.T, s=gain.s, tick=gain.tick, beta=gain.beta, origin=level)
        self._patch = _Patch(pid=self._pid, start=int(tick), end=int(tick) + self.tau, e_star=e_star, gain=gain,
                             F=gain.F if gain is not None else None, P=gain.P if gain is not None else None,
                             certified=certified, robust=bool(chk.robust_ok) if chk is not None else False,
                             level=level, reason=reason, checked_at=int(tick))
        self.counters[f"level_{level.split(':')[0]}"] += 1
        self.counters["certified_patches" if certified else "uncertified_patches"] += 1
        if certified:
            self.last_verified = gain
        elif self.worker.mode != "off":
            self._request_adopt(e, s, tick)

    def act(self, e: np.ndarray, s: np.ndarray, tick: int) -> TeacherAction:
        """The action of the active patch, or (no patch) of a patch that would start now."""
        e = np.asarray(e, dtype=float)
        s = np.asarray(s, dtype=float)
        p = self._patch
        if p is None:
            return self._standby(e, s, tick)
        if p.F is None:
            a, value = self.standstill(e, s), math.nan
        else:
            e_hat = e - p.e_star
            a = p.F @ e_hat
            value = float(e_hat @ p.P @ e_hat)
            # the certificate: from the state it was checked at, the next states stay in S and in the
            # ellipsoid (that state itself may lie outside S: a trigger outside S)
            if p.certified and self.cfg.lmi.void_on_exit != "off" and \
                    (value > 1.0 or (tick > p.checked_at and not self.sets.in_S(e))):
                self._void(p, "ellipsoid" if value > 1.0 else "S", tick)
        clipped = not self.sets.in_A(a)
        if clipped:
            a = self.sets.clip_action(a)
            self.counters["clipped_ticks"] += 1
        age = int(tick - p.gain.tick) if p.gain is not None else -1
        first = not p.acted
        if first:
            p.acted = True
            self.first_action_ages.append(age)
            self.first_actions.append((age, p.certified, p.level))
            if len(self.first_actions) > 100000:
                del self.first_actions[:50000], self.first_action_ages[:50000]
            self.counters[f"first_age_{(age if age < 5 else '5+') if age >= 0 else 'none'}"] += 1
        self.counters["certified_ticks" if p.certified else "uncertified_ticks"] += 1
        return TeacherAction(action=a, certified=p.certified, patch_active=True, patch_start=p.start, age_ticks=age,
                             level=p.level, e_star=p.e_star.copy(), tick=int(tick), reason=p.reason,
                             robust=p.robust, first_action=first, value=value, clipped=clipped, patch_id=p.pid)

    def _void(self, p: _Patch, left: str, tick: int) -> None:
        """The state left the certified gain's ellipsoid or S (``left``): the robot did not follow the
        model, so the certificate, a statement about the model from the patch's start, says nothing
        about this state. The rest of the window is uncertified; with ``void_on_exit: resolve``
        :meth:`observe` asks the worker for a gain for the state, as for any uncertified patch, and one
        that certifies is adopted; with ``flag`` the same gain acts on."""
        p.certified = p.robust = False
        p.void = True
        p.level = f"void:{p.level}"
        self.counters[f"void_left_{left}"] += 1
        log.debug("HA-Teacher: patch %d left its certified %s at tick %d: uncertified (void_on_exit %s)", p.pid, left,
                  tick, self.cfg.lmi.void_on_exit)

    def observe(self, e: np.ndarray, s: np.ndarray, tick: int) -> None:
        """Feed the solve-ahead worker with the latest state (cheap unless a solve is needed)."""
        if self.worker.mode == "off":
            return
        e = np.asarray(e, dtype=float)
        s = np.asarray(s, dtype=float)
        if e.shape != (STATE_DIM,) or not np.all(np.isfinite(e)) or not np.all(np.isfinite(s)):
            return
        prev, self._e_prev = self._e_prev, e.copy()
        p = self._patch
        if p is not None and not p.certified:
            if not p.adopt_pending and not (p.void and self.cfg.lmi.void_on_exit == "flag"):
                self._request_adopt(e, s, tick)
            return
        if not self.cfg.worker.ahead:
            return
        e_pred = e + (e - prev) if (self.cfg.worker.predict and prev is not None) else e
        if not self.worker.idle:
            return
        if self.at_hand is not None:
            chk = self._check(self.at_hand, e_pred, s, self.centre(e_pred), self.tau)
            if chk.certified:
                return
        self.counters["worker_requests"] += 1
        self.worker.submit(_Request("ahead", int(tick), s.copy(), e_pred,
                                    self.centre(e_pred), self.tau,
                                    time_limit_s=self.cfg.solver.time_limit_s))

    def reset(self) -> None:
        """A new episode: no patch, no gain carried over (the verified default gain stays), counters kept."""
        self.schedule.reset()
        self._patch = None
        self._e_prev = None
        self.last_verified = None
        self.at_hand = None
        self.worker.close()
        self.worker = SolveAheadWorker(self.cfg, self.cfg.worker.mode)

    def close(self) -> None:
        """Stop the worker (idempotent)."""
        self.worker.close()

    def __enter__(self) -> "Teacher":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def status(self) -> dict[str, object]:
        """Counters and gain-age statistics (for status messages and reports).

        ``age0_fraction``: patches whose first action used a gain solved for that very tick;
        ``certified_first_fraction``: patches whose first action was certified (any age)."""
        fa = self.first_actions
        ages = np.array([a for a, _, _ in fa]) if fa else np.zeros(0)
        cert = np.array([c for _, c, _ in fa]) if fa else np.zeros(0, dtype=bool)
        return {"counters": dict(self.counters), "patches": len(fa),
                "age0_fraction": float(np.mean(ages == 0)) if ages.size else math.nan,
                "certified_first_fraction": float(np.mean(cert)) if cert.size else math.nan,
                "age0_certified_fraction": float(np.mean((ages == 0) & cert)) if ages.size else math.nan,
                "age_max_certified": int(ages[cert].max()) if cert.any() else -1,
                "default_gain": self.default_gain is not None, "warning": self.startup_warning}

    # --- internals -------------------------------------------------------------------------
    def _request_adopt(self, e: np.ndarray, s: np.ndarray, tick: int) -> None:
        p = self._patch
        if p is None:
            return
        p.adopt_pending = True
        self.counters["adopt_requests"] += 1
        self.worker.submit(_Request("adopt", int(tick), s.copy(), e.copy(), p.e_star.copy(), max(p.end - tick, 1),
                                    pid=p.pid, time_limit_s=self.cfg.solver.time_limit_s))

    def _poll(self, e: np.ndarray, s: np.ndarray, tick: int, valid: bool) -> None:
        for req, out in self.worker.poll():
            res = out.result
            self.counters[f"worker_{res.status}"] += 1
            if res.gain is None:
                if req.kind == "adopt" and self._patch is not None and self._patch.pid == req.pid:
                    self._patch.adopt_pending = False
                continue
            res.gain.origin = req.kind
            if req.kind == "ahead":
                self.at_hand = res.gain
                continue
            p = self._patch
            if p is None or p.pid != req.pid:
                continue
            p.adopt_pending = False
            if p.certified or not valid:
                continue
            tau_rem = max(p.end - tick, 1)
            chk = self._check(res.gain, e, s, p.e_star, tau_rem)
            g = chk.gain  # type: ignore[attr-defined]
            if chk.certified:
                p.gain = Gain(Q=g.Q, R=g.R, T=g.T, s=g.s, tick=g.tick, beta=g.beta, origin="adopted")
                p.F, p.P = p.gain.F, p.gain.P
                p.certified, p.robust, p.level, p.void, p.checked_at = True, chk.robust_ok, "adopted", False, int(tick)
                self.last_verified = p.gain
                self.counters["adopted"] += 1
            elif chk.lmi_ok:
                # still no certificate: keep acting with the best verified gain there is for *this* state
                cur = self._check(p.gain, e, s, p.e_star, tau_rem) if p.gain is not None else None
                if cur is None or not cur.lmi_ok or chk.rank() < cur.rank():
                    p.gain = Gain(Q=g.Q, R=g.R, T=g.T, s=g.s, tick=g.tick, beta=g.beta, origin="refreshed")
                    p.F, p.P = p.gain.F, p.gain.P
                    p.level = "best_uncertified:refreshed"
                    self.counters["uncertified_refreshed"] += 1

    def _failed(self, err: Exception, e: np.ndarray, s: np.ndarray, tick: int, where: str) -> TeacherAction:
        """An exception in the control path: counted, logged, and the stand-still action instead."""
        self.counters["exception"] += 1
        log.exception("HA-Teacher %s failed: %s", where, err)
        return self._standstill_action(e, s, tick, f"exception: {err!r}")

    def _safe_standby(self, e: np.ndarray, s: np.ndarray, tick: int) -> TeacherAction:
        """The deferred standby candidate of :meth:`step` (never raises)."""
        try:
            return self._standby(e, s, tick)
        except Exception as err:  # noqa: BLE001 - never an exception in the control path
            return self._failed(err, e, s, tick, "standby")

    def _standby(self, e: np.ndarray, s: np.ndarray, tick: int) -> TeacherAction:
        e_star = self.centre(e)
        for level, gain in (("presolved", self.at_hand), ("default", self.default_gain)):
            if gain is None:
                continue
            chk = self._check(gain, e, s, e_star, self.tau)
            if chk.lmi_ok and (chk.certified or level == "default"):
                g = chk.gain  # type: ignore[attr-defined]
                e_hat = e - e_star
                a = g.F @ e_hat
                clipped = not self.sets.in_A(a)
                if clipped:
                    a = self.sets.clip_action(a)
                return TeacherAction(action=a, certified=chk.certified, patch_active=False, patch_start=None,
                                     age_ticks=int(tick - g.tick), level=level, e_star=e_star, tick=int(tick),
                                     reason="standby", robust=chk.robust_ok, value=chk.level, clipped=clipped)
        return self._standstill_action(e, s, tick, "standby")

    def _standstill_action(self, e: np.ndarray, s: np.ndarray, tick: int, reason: str) -> TeacherAction:
        p = self._patch
        try:
            a = self.standstill(e, s)
        except Exception:  # noqa: BLE001
            a = np.zeros(ACTION_DIM)
        e_star = p.e_star.copy() if p is not None else np.zeros(STATE_DIM)
        return TeacherAction(action=a, certified=False, patch_active=p is not None,
                             patch_start=p.start if p is not None else None, age_ticks=-1, level="standstill",
                             e_star=e_star, tick=int(tick), reason=reason, patch_id=p.pid if p is not None else 0)
