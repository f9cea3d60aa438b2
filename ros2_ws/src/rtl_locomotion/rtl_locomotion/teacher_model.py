"""HA-Teacher's physics model and sets (paper Section IV-C, REFERENCE §1-§2), ROS-free and solver-free.

Everything the teacher's LMI and the coordinator share lives here:

* the real-time model ``e^(t+1) = A(s(k)) e^(t) + B a(t)`` (paper, "HA-Teacher: Safety Critical Design"):
  ``A(s)`` is the identity plus ``T`` couplings ``h <- vz`` and ``[roll, pitch, yaw] <- T R(roll, pitch, yaw) w``
  (R a true rotation, REFERENCE §2 Decision); ``B`` maps ``a_v`` to ``v`` and ``a_w`` to ``w`` with gain ``T``;
* the sets as ``C, c, D, d``: safety set ``S = {-c <= C e <= c}``, self-learning space
  ``L = {-eta c <= C e <= eta c}``, patch ``P_k = {-theta c <= C (e - e*) <= theta c}`` and action set
  ``A = {-d <= D a <= d}``;
* the typed configuration of the teacher (``config/teacher.yaml``) with its start-up validation
  (``theta + chi eta < 1`` and ``tau >= tau_min`` of Theorem 2);
* Theorem 2's horizon ``tau_min`` and its best ``epsilon``.

Units: state ``e = s - s_d`` is ``[h (m), roll, pitch, yaw (rad), vx, vy, vz (m/s), wx, wy, wz (rad/s)]``
(velocities in the heading frame, ``e_yaw = 0``); action ``a = [a_v (3) m/s^2, a_w (3) rad/s^2]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rtl_common.config import ConfigError, load_yaml, spec

STATE_DIM = 10
ACTION_DIM = 6
STATE_NAMES = ("h", "roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz")
ACTION_NAMES = ("a_vx", "a_vy", "a_vz", "a_wx", "a_wy", "a_wz")
I_H, I_ROLL, I_PITCH, I_YAW, I_VX, I_VY, I_VZ, I_WX, I_WY, I_WZ = range(STATE_DIM)
RPY = slice(I_ROLL, I_YAW + 1)
VEL = slice(I_VX, I_VZ + 1)
OMEGA = slice(I_WX, I_WZ + 1)

CONFIG_DIR = Path(__file__).with_name("config")
#: profile name -> file in the package's config directory
PROFILES = {"default": "teacher.yaml", "teacher": "teacher.yaml", "paper": "teacher_paper.yaml",
            "teacher_paper": "teacher_paper.yaml", "wild": "teacher_wild.yaml", "teacher_wild": "teacher_wild.yaml"}


# --------------------------------------------------------------------------------------------
# Rotation and the real-time model
# --------------------------------------------------------------------------------------------

def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """ZYX rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` (body -> world), a true rotation matrix."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


@dataclass(frozen=True)
class TeacherModel:
    """The paper's real-time model ``(A(s(k)), B(s(k)))`` at sampling period ``period`` (s).

    ``discretization="euler"`` is the paper's: positions integrate the velocity of the previous step,
    ``B`` acts on velocities only. ``"zoh"`` is the exact sampled model of the double integrators under
    an acceleration held over the step: ``h <- h + T vz + T^2/2 a_z`` and
    ``rpy <- rpy + T R w + T^2/2 R a_w`` (same ``A``).

    ``R`` is ``R(roll, pitch, yaw)`` of ``s(k)`` with ``rotate`` (the paper's), else the identity. The state's
    angular velocity ``w`` is in the heading frame, and heading-frame rates map to Euler rates by
    ``[[1/cos(pitch), 0, 0], [0, 1, 0], [tan(pitch), 0, 1]]``: the identity to first order, at any yaw.
    The paper's ``R`` turns that map by the heading (it belongs with world-frame rates), so at a heading
    of 90 degrees the model has the roll rate drive the pitch.
    """

    period: float
    rotate: bool = False
    discretization: str = "euler"

    def rotation(self, s: np.ndarray) -> np.ndarray:
        """``R(roll, pitch, yaw)`` of the *state* ``s`` (not the error); identity if ``rotate`` is off."""
        if not self.rotate:
            return np.eye(3)
        return rotation_rpy(float(s[I_ROLL]), float(s[I_PITCH]), float(s[I_YAW]))

    def A(self, s: np.ndarray) -> np.ndarray:
        """``A(s)`` (10x10): identity, ``h <- T vz``, ``rpy <- T R(rpy) w``."""
        a = np.eye(STATE_DIM)
        a[I_H, I_VZ] = self.period
        a[RPY, OMEGA] = self.period * self.rotation(s)
        return a

    def B(self, s: np.ndarray | None = None) -> np.ndarray:
        """``B(s)`` (10x6): ``v <- T a_v``, ``w <- T a_w`` (plus ``T^2/2`` on h and rpy for ``zoh``)."""
        t = self.period
        b = np.zeros((STATE_DIM, ACTION_DIM))
        b[VEL, 0:3] = t * np.eye(3)
        b[OMEGA, 3:6] = t * np.eye(3)
        if self.discretization == "zoh":
            b[I_H, 2] = 0.5 * t * t
            r = self.rotation(s) if s is not None else np.eye(3)
            b[RPY, 3:6] = 0.5 * t * t * r
        return b

    def frame(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Orthogonal ``(S, U)`` with ``A(s) = S' A(0) S`` and ``B(s) = S' B(0) U``.

        ``S`` rotates the angular-velocity block by ``R(s)``, ``U`` the angular-acceleration block. A patch
        ``(Q0, R0, T0)`` for the attitude-free model maps to ``(S' Q0 S, U' R0 S, U' T0 U)`` at ``s``: the
        Schur, action-box and decrease LMIs are congruent, hence hold exactly at every attitude (the
        patch box too while C has no angular-velocity columns). Used to carry a pre-solved gain to the
        attitude at the trigger; the carried gain is still checked against the actual ``A(s(k))``.
        """
        r = self.rotation(s)
        big_s = np.eye(STATE_DIM)
        big_s[OMEGA, OMEGA] = r
        big_u = np.eye(ACTION_DIM)
        big_u[3:6, 3:6] = r
        return big_s, big_u


# --------------------------------------------------------------------------------------------
# Sets
# --------------------------------------------------------------------------------------------

REGION_L = "L"
REGION_MARGIN = "S\\L"
REGION_OUTSIDE = "outside_S"
REGION_INVALID = "invalid"


@dataclass(frozen=True)
class TeacherSets:
    """``S``, ``L``, the patch box and ``A`` as matrices (``C (p,10)``, ``c (p,)``, ``D (q,6)``, ``d (q,)``)."""

    C: np.ndarray
    c: np.ndarray
    D: np.ndarray
    d: np.ndarray
    eta: float
    theta: float
    G: np.ndarray = field(default_factory=lambda: np.zeros((0, STATE_DIM)))   # guard rows (r, 10)
    g: np.ndarray = field(default_factory=lambda: np.zeros(0))                # guard bounds (r,)
    A_d: np.ndarray | None = None    # bounds of A over the rows of D; d is the teacher's box inside it (None: d)

    def guard_ok(self, e: np.ndarray) -> bool:
        """No guard row exceeded (``|G e| <= g``); always true without guard rows."""
        return not len(self.g) or bool(np.all(np.abs(self.G @ np.asarray(e, dtype=float)) <= self.g))

    def rows(self, e: np.ndarray) -> np.ndarray:
        """``|C e| / c`` per safety row (1 = the edge of S, eta = the edge of L)."""
        return np.abs(self.C @ np.asarray(e, dtype=float)) / self.c

    def in_S(self, e: np.ndarray) -> bool:
        return bool(np.all(self.rows(e) <= 1.0))

    def in_L(self, e: np.ndarray) -> bool:
        """Inside L: every safety row within eta of S and no guard row exceeded."""
        return bool(np.all(self.rows(e) <= self.eta)) and self.guard_ok(e)

    def region(self, e: np.ndarray) -> str:
        """``"L"``, ``"S\\L"``, ``"outside_S"`` or ``"invalid"`` (non-finite or wrong shape)."""
        e = np.asarray(e, dtype=float)
        if e.shape != (STATE_DIM,) or not np.all(np.isfinite(e)):
            return REGION_INVALID
        r = self.rows(e)
        if np.all(r <= self.eta) and self.guard_ok(e):
            return REGION_L
        if np.all(r <= 1.0):
            return REGION_MARGIN
        return REGION_OUTSIDE

    def in_patch(self, e: np.ndarray, e_star: np.ndarray) -> bool:
        """``e`` inside the patch box around ``e*``."""
        return bool(np.all(np.abs(self.C @ (np.asarray(e) - np.asarray(e_star))) <= self.theta * self.c))

    def patch_centre(self, e: np.ndarray, chi: float, rest: bool = True) -> np.ndarray:
        """``e* = chi e(k)`` (paper eq. 11).

        ``rest`` (default): the components that move the error by themselves (``vz`` and the angular
        rates, which A integrates into h and the attitude) are set to 0, so ``e*`` is a rest point,
        ``A e* = e*``. Otherwise the model of ``e^ = e - e*`` has a constant drift ``(A - I) e*`` that the
        paper's eq. 13 leaves out. For ``e(k)`` outside S (a trigger the paper does not define) ``e(k)``
        is first scaled back onto S's boundary, so that ``e*`` stays inside L when ``chi < eta``."""
        e = np.asarray(e, dtype=float)
        worst = float(np.max(self.rows(e))) if e.shape == (STATE_DIM,) else 0.0
        out = chi * (e / worst if worst > 1.0 else e)
        if rest and out.shape == (STATE_DIM,):
            out = out.copy()
            out[I_VZ] = 0.0
            out[OMEGA] = 0.0
        return out

    def in_A(self, a: np.ndarray) -> bool:
        a = np.asarray(a, dtype=float)
        bound = self.d if self.A_d is None else self.A_d
        return a.shape == (ACTION_DIM,) and bool(np.all(np.isfinite(a))) and bool(np.all(np.abs(self.D @ a) <= bound))

    def action_limits(self) -> np.ndarray:
        """Elementwise bound implied by ``A`` for each action component (inf where unconstrained)."""
        lim = np.full(ACTION_DIM, np.inf)
        for row, bound in zip(self.D, self.d):
            for j in np.flatnonzero(np.abs(row) > 0):
                if np.count_nonzero(row) == 1:
                    lim[j] = min(lim[j], bound / abs(row[j]))
        return lim

    def clip_action(self, a: np.ndarray) -> np.ndarray:
        """Project ``a`` into the teacher's box ``d`` (inside A; elementwise clip for box rows, else a uniform
        scaling toward 0)."""
        a = np.asarray(a, dtype=float)
        lim = self.action_limits()
        out = np.clip(a, -lim, lim)
        excess = np.max(np.abs(self.D @ out) / self.d)
        if excess > 1.0:
            out = out / excess
        return out


# --------------------------------------------------------------------------------------------
# Theorem 2
# --------------------------------------------------------------------------------------------

def tau_min(chi: float, alpha: float, epsilon: float) -> float:
    """Theorem 2: ``(ln(1 - (1+eps) chi^2) - 2 ln(1 + 1/eps) - ln(1 + chi)) / ln(alpha)`` (inf if undefined)."""
    inner = 1.0 - (1.0 + epsilon) * chi * chi
    if not (0.0 < alpha < 1.0) or epsilon <= 0.0 or inner <= 0.0:
        return math.inf
    return (math.log(inner) - 2.0 * math.log(1.0 + 1.0 / epsilon) - math.log(1.0 + chi)) / math.log(alpha)


def best_epsilon(chi: float, alpha: float) -> tuple[float, float]:
    """The ``epsilon`` that minimises Theorem 2's ``tau_min`` (it holds for every eps > 0), and that minimum."""
    hi = 1.0 / (chi * chi) - 1.0          # 1 - (1+eps) chi^2 > 0
    lo, top = 1e-6, min(hi * (1 - 1e-9), 1e6)
    # tau_min(eps) is unimodal on (0, hi): golden-section search on log(eps).
    a, b = math.log(lo), math.log(top)
    g = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = tau_min(chi, alpha, math.exp(x1)), tau_min(chi, alpha, math.exp(x2))
    for _ in range(200):
        if f1 <= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = tau_min(chi, alpha, math.exp(x1))
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = tau_min(chi, alpha, math.exp(x2))
    eps = math.exp((a + b) / 2.0)
    return eps, tau_min(chi, alpha, eps)


def decay_factor(alpha: float, kappa: float, gamma: float) -> float:
    """Nominal contraction of ``V = e^' P e^`` per step that LMI 5 demands:
    ``(alpha - (1+1/gamma) kappa) / (1+gamma)``."""
    return (alpha - (1.0 + 1.0 / gamma) * kappa) / (1.0 + gamma)


def best_gamma(alpha: float, kappa: float) -> float:
    """The ``gamma`` that makes LMI 5 least demanding (maximises :func:`decay_factor`)."""
    a = alpha - kappa
    if a <= 0.0 or kappa <= 0.0:
        return 1.0
    return (kappa + math.sqrt(kappa * kappa + a * kappa)) / a


# --------------------------------------------------------------------------------------------
# Configuration (config/teacher.yaml)
# --------------------------------------------------------------------------------------------

def _unit_rows(n: int, idx: list[int]) -> list[list[float]]:
    return [[1.0 if j == i else 0.0 for j in range(n)] for i in idx]


@dataclass
class ModelConfig:
    """The real-time model ``A(s(k)), B`` (paper Section IV-C)."""

    period: float = spec(0.02, gt=0.0, le=0.1, doc="T, s: sampling period of the model (= the control period)")
    rotate: bool = spec(False, doc="A's attitude rows: rpy <- rpy + T R(roll, pitch, yaw) w, the paper's; false: "
                             "rpy <- rpy + T w, the map of heading-frame rates to Euler rates to first order "
                             "(our profiles: R turns it by the heading)")
    discretization: str = spec("euler", choices=("euler", "zoh"),
                               doc="euler: the paper's B; zoh: exact sampled double integrators (T^2/2 on h, rpy)")


@dataclass
class SetsConfig:
    """Safety set S, self-learning space L and action set A as C, c, D, d (REFERENCE §1)."""

    C: list[list[float]] = spec(_unit_rows(STATE_DIM, [I_H, I_VX]), ge=-1e3, le=1e3,
                                doc="safety rows over e (p x 10); default |e_h| and |e_vx|")
    c: list[float] = spec([0.15, 0.4], gt=0.0, le=1e3, doc="S = {-c <= C e <= c} (p), units of each row")
    D: list[list[float]] = spec(_unit_rows(ACTION_DIM, list(range(ACTION_DIM))), ge=-1e3, le=1e3,
                                doc="action rows over a (q x 6); default identity")
    d: list[float] = spec([10.0, 10.0, 10.0, 20.0, 20.0, 20.0], gt=0.0, le=1e4,
                          doc="A = {-d <= D a <= d} (q): m/s^2 for a_v, rad/s^2 for a_w")
    eta: float = spec(0.7, gt=0.0, lt=1.0, doc="L = {-eta c <= C e <= eta c}")
    guard_C: list[list[float]] = spec([], ge=-1e3, le=1e3,
                                      doc="guard rows over e (r x 10): a patch also starts when |G e| > g "
                                          "(early warning, e.g. angular rates); not part of S or the certificate")
    guard_c: list[float] = spec([], gt=0.0, le=1e3, doc="guard bounds g (r), units of each row")
    teacher_d: list[float] = spec([], gt=0.0, le=1e4,
                                  doc="the teacher's own action box over the rows of D (LMI 3, its clipping), "
                                      "inside A: gentler gains than A allows; empty = d")

    def validate(self) -> None:
        if self.teacher_d and (len(self.teacher_d) != len(self.d)
                               or any(t > a for t, a in zip(self.teacher_d, self.d))):
            raise ValueError("teacher_d must have one bound per row of D, each at most the matching d")
        if any(len(r) != STATE_DIM for r in self.guard_C) or len(self.guard_c) != len(self.guard_C):
            raise ValueError(f"guard_C must be rows of {STATE_DIM} numbers with one bound each in guard_c")
        if not self.C or any(len(r) != STATE_DIM for r in self.C):
            raise ValueError(f"C must be a non-empty list of rows of {STATE_DIM} numbers")
        if len(self.c) != len(self.C):
            raise ValueError(f"c must have one bound per row of C ({len(self.C)}), got {len(self.c)}")
        if not self.D or any(len(r) != ACTION_DIM for r in self.D):
            raise ValueError(f"D must be a non-empty list of rows of {ACTION_DIM} numbers")
        if len(self.d) != len(self.D):
            raise ValueError(f"d must have one bound per row of D ({len(self.D)}), got {len(self.d)}")
        if any(not any(r) for r in self.C) or any(not any(r) for r in self.D):
            raise ValueError("rows of C and D must not be all zero")


@dataclass
class PatchConfig:
    """Real-time patch and its LMI parameters (paper eq. 8-15, Theorems 1-2)."""

    chi: float = spec(0.6, gt=0.0, lt=1.0, doc="patch centre e* = chi e(k)")
    theta: float = spec(0.575, gt=0.0, lt=1.0, doc="patch box half-width, fraction of c")
    alpha: float = spec(0.95, gt=0.0, lt=1.0, doc="decay of V = e^' P e^ per step (with mismatch)")
    kappa: float = spec(0.01, ge=0.0, lt=1.0, doc="Lipschitz bound of the model mismatch h (Assumption 1)")
    gamma: float = spec(0.1, gt=0.0, le=100.0, doc="free parameter of LMI 5")
    tau: int = spec(61, ge=1, le=100000, doc="teaching horizon, control steps")
    epsilon: float = spec(0.9, gt=0.0, le=1e6, doc="free parameter of Theorem 2's tau_min")
    centre: str = spec("rest", choices=("rest", "paper"),
                       doc="rest: e* = chi e(k) with vz and angular rates 0 (a rest point of A); paper: chi e(k)")


@dataclass
class LmiConfig:
    """How the five LMIs of Theorem 1 are posed and when a gain counts as certified."""

    containment: str = spec("schur", choices=("schur", "paper"),
                            doc="LMI 4: 'schur' [[1, e^'], [e^, Q]] >= 0 (exact); 'paper' Q - n diag^2(e^) > 0")
    certify: str = spec("robust", choices=("theorem1", "nominal", "robust"),
                        doc="certified = the five LMIs, plus Definition 2 on the nominal model or under Assumption 1")
    mismatch: str = spec("any", choices=("any", "actuated"),
                         doc="robust check: Assumption 1 as stated, or the mismatch is an acceleration "
                             "error (in the range of B)")
    definition2_rows: bool = spec(False, doc="add Definition 2 (i), (iii) as rows on the ellipsoid to the solve")
    margin: float = spec(1e-6, ge=0.0, le=1e-2, doc="strictness: each LMI >= margin I (normalised units)")
    containment_margin: float = spec(1e-3, ge=0.0, lt=0.5, doc="certified only if e^' P e^ <= 1 - this")
    void_on_exit: str = spec("flag", choices=("off", "flag", "resolve"),
                             doc="a certified patch whose state leaves its ellipsoid (e^' P e^ > 1) or S (the "
                                 "robot did not follow the model): 'flag': the rest of the window is "
                                 "uncertified, the same gain acts; 'resolve': also ask the worker for a gain "
                                 "for the state (adopted if it certifies); 'off': the trigger's certificate "
                                 "stands for the whole window")
    regularization: float = spec(1e-4, ge=0.0, le=1.0,
                                 doc="mu in the objective beta + mu/2 |(Q, R, T)|_F^2 (normalised units)")
    state_scale: list[float] = spec([0.15, 0.35, 0.35, 0.35, 0.4, 0.4, 0.4, 1.0, 1.0, 1.0], gt=0.0, le=1e3,
                                    length=STATE_DIM, doc="normalisation of e inside the solver (numerics only)")
    check_tolerance: float = spec(1e-12, gt=0.0, le=1e-6,
                                  doc="an LMI passes if lambda_min > this * max(1, |M|_2)")


@dataclass
class SolverConfig:
    """Interior-point settings (Clarabel) and time budgets."""

    max_iter: int = spec(60, ge=5, le=1000)
    tol_gap: float = spec(1e-7, gt=0.0, le=1e-2, doc="absolute and relative duality gap tolerance")
    tol_feas: float = spec(1e-8, gt=0.0, le=1e-2)
    time_limit_s: float = spec(0.05, gt=0.0, le=10.0, doc="a solve that takes longer counts as timed out")
    trigger_budget_s: float = spec(0.008, ge=0.0, le=1.0,
                                   doc="solve at the trigger tick itself within this budget (0: no)")
    couple_cascade: list[float] = spec([0.2, 0.0], ge=0.0, le=100.0,
                                       doc="solve stages: channels whose normalised error is below the "
                                           "threshold get their own blocks (a restriction, faster); the next "
                                           "stage runs only if the gain does not certify; 0 = exact")
    split_cascade: list[float] = spec([], ge=0.0, le=100.0,
                                      doc="thresholds of couple_cascade whose stage is first tried with translation "
                                          "(h, vx, vy) and attitude as two separate coupled blocks (faster; no "
                                          "gain from one kind of error to the other kind of action)")
    decay_cascade: list[float] = spec([1.0, 0.6, 0.35], gt=0.0, le=1.0,
                                      doc="then ask LMI 5 for decay alpha * this (firmer gains; still satisfies the "
                                          "profile's LMI 5) when Definition 2 fails at the profile's alpha")
    rank_tolerance: float = spec(0.01, ge=0.0, le=1.0,
                                 doc="uncertified gains that rank the same within this (absolute on the "
                                     "trajectory's excess over S, relative on the level) are tied; the one "
                                     "solved for the latest state acts (the trigger's own solve, age 0)")
    iterative_refinement: bool = spec(False, doc="Clarabel's iterative refinement (slower; the check decides anyway)")
    wall_clock_budgets: bool = spec(True, doc="false: ignore every time limit and budget, so a run depends only "
                                              "on its inputs (the fast loop, equivalence tests); never on a robot")

    def validate(self) -> None:
        if not self.couple_cascade:
            raise ValueError("couple_cascade needs at least one stage (0.0 = the exact problem)")
        stray = [t for t in self.split_cascade if t not in self.couple_cascade]
        if stray:
            raise ValueError(f"split_cascade {stray} not in couple_cascade {self.couple_cascade}: each split stage "
                             "runs before the coupled stage of the same threshold")


@dataclass
class WorkerConfig:
    """The solve-ahead worker that keeps a certified patch for a nearby state at hand."""

    mode: str = spec("thread", choices=("thread", "process", "inline", "off"),
                     doc="thread: background; process: a child process (no GIL contention); "
                         "inline: in observe() (deterministic); off: none")
    predict: bool = spec(True, doc="solve for the one-step extrapolation e(k) + (e(k) - e(k-1))")
    ahead: bool = spec(True, doc="keep a gain solved ahead while no patch is active (false: the trigger tick "
                                 "solves for its own state; for untimed inline runs such as the fast loop, "
                                 "where that solve can always finish)")


@dataclass
class EarlyHandbackConfig:
    """Event-triggered early hand-back (off by default; Theorem 2 alone does not cover it)."""

    enabled: bool = spec(False, doc="hand back before tau once e is well inside L")
    min_ticks: int = spec(5, ge=1, le=100000, doc="teacher acts at least this many steps")
    level: float = spec(0.8, gt=0.0, le=1.0, doc="hand back when |C e| <= level * eta * c")


@dataclass
class ProbationConfig:
    """Longer teaching for a student that drives the robot out again at once (off by default).

    A trigger within ``quick_ticks`` of a hand-back puts the student on probation: at the end of that
    window, although ``e`` is back in L, the teacher keeps acting for 1 more window (each a new certified
    patch at the state of its start); every further quick re-trigger doubles the count, up to
    ``max_windows``; a trigger after a longer student spell resets it. Decided from ``e`` alone, so the
    teacher's and the coordinator's schedules stay in step. Each window is a full patch of tau >= tau_min
    (Theorem 2), so the guarantees are those of a re-patch."""

    enabled: bool = spec(False, doc="keep teaching after quick re-triggers (see the class docstring)")
    quick_ticks: int = spec(25, ge=1, le=100000, doc="a trigger this few ticks after a hand-back is quick")
    max_windows: int = spec(8, ge=1, le=1000, doc="at most this many windows in a row after quick re-triggers")


@dataclass
class StudentAuthorityConfig:
    """Less authority for a student that drives the robot out again at once (the coordinator; off by default).

    A departure from the paper, for students that cannot be trusted: each quick re-trigger (a trigger
    within ``probation.quick_ticks`` of a hand-back) multiplies the student's authority by ``cut``, down to
    ``min_fraction``; on the student's ticks its action is clipped to that fraction of A's per-component
    bounds (reason ``student_limited``), and each student tick regains authority at the rate that brings
    it from ``min_fraction`` back to full in ``recovery_s`` of student time. A student that does not
    re-trigger at once is never limited. The teacher's actions and the schedule are not affected."""

    enabled: bool = spec(False, doc="scale the student's action box down after quick re-triggers")
    cut: float = spec(0.5, gt=0.0, lt=1.0, doc="authority factor per quick re-trigger")
    min_fraction: float = spec(0.03125, gt=0.0, le=1.0, doc="lowest authority, a fraction of A's bounds")
    recovery_s: float = spec(10.0, gt=0.0, le=3600.0, doc="student time, s, from min_fraction back to full")


@dataclass
class StandstillConfig:
    """Last-resort action when no verified gain exists: hold height and attitude, stop moving (clipped to A)."""

    kp_h: float = spec(50.0, ge=0.0, le=1000.0, doc="1/s^2 on e_h")
    kd_v: float = spec(5.0, ge=0.0, le=1000.0, doc="1/s on the linear velocity s_v (stop)")
    kp_rp: float = spec(50.0, ge=0.0, le=1000.0, doc="1/s^2 on roll and pitch")
    kd_w: float = spec(10.0, ge=0.0, le=1000.0, doc="1/s on the angular velocity s_w")


def standstill_action(e: np.ndarray, s: np.ndarray | None, cfg: StandstillConfig, sets: "TeacherSets") -> np.ndarray:
    """The conservative stand-still (6,): hold height and attitude, stop moving, clipped into A.

    ``a_v = -kd_v s_v`` (``a_z`` also ``- kp_h e_h``), ``a_roll/pitch = -kp_rp s_rp - kd_w s_w``,
    ``a_yaw = -kd_w e_wz``. Non-finite entries count as 0; without ``s`` (or with a wrong shape) the
    error stands in for it (they differ only by the reference: vx_ref, wz_ref and the height)."""
    e = np.nan_to_num(np.asarray(e, dtype=float).reshape(-1), nan=0.0, posinf=0.0, neginf=0.0)
    if e.shape != (STATE_DIM,):
        return np.zeros(ACTION_DIM)
    s = e if s is None else np.nan_to_num(np.asarray(s, dtype=float).reshape(-1), nan=0.0, posinf=0.0, neginf=0.0)
    if s.shape != (STATE_DIM,):
        s = e
    a = np.zeros(ACTION_DIM)
    a[0:3] = -cfg.kd_v * s[VEL]
    a[2] += -cfg.kp_h * e[I_H]
    a[3] = -cfg.kp_rp * s[I_ROLL] - cfg.kd_w * s[OMEGA][0]
    a[4] = -cfg.kp_rp * s[I_PITCH] - cfg.kd_w * s[OMEGA][1]
    a[5] = -cfg.kd_w * e[OMEGA][2]
    return sets.clip_action(a)


@dataclass
class TeacherConfig:
    """HA-Teacher: model, sets, patch parameters, LMI form, solver, worker, fallbacks."""

    profile: str = spec("custom", doc="profile name, shown in status and reports")
    model: ModelConfig = field(default_factory=ModelConfig)
    sets: SetsConfig = field(default_factory=SetsConfig)
    patch: PatchConfig = field(default_factory=PatchConfig)
    lmi: LmiConfig = field(default_factory=LmiConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    worker: WorkerConfig = field(default_factory=WorkerConfig)
    early_handback: EarlyHandbackConfig = field(default_factory=EarlyHandbackConfig)
    probation: ProbationConfig = field(default_factory=ProbationConfig)
    student_authority: StudentAuthorityConfig = field(default_factory=StudentAuthorityConfig)
    standstill: StandstillConfig = field(default_factory=StandstillConfig)

    def validate(self) -> None:
        p, eta = self.patch, self.sets.eta
        if p.theta + p.chi * eta >= 1.0:
            raise ValueError(f"patch.theta + patch.chi * sets.eta must be < 1 (Theorem 1), got "
                             f"{p.theta} + {p.chi} * {eta} = {p.theta + p.chi * eta:.6g}")
        tmin = tau_min(p.chi, p.alpha, p.epsilon)
        if p.tau < tmin:
            eps_best, t_best = best_epsilon(p.chi, p.alpha)
            raise ValueError(f"patch.tau = {p.tau} is below Theorem 2's tau_min = {tmin:.4g} (chi {p.chi}, "
                             f"alpha {p.alpha}, epsilon {p.epsilon}); the smallest tau_min is {t_best:.4g} "
                             f"at epsilon {eps_best:.4g}: set tau >= {math.ceil(t_best)}")

    # --- derived objects ---
    def teacher_model(self) -> TeacherModel:
        return TeacherModel(period=self.model.period, rotate=self.model.rotate,
                            discretization=self.model.discretization)

    def teacher_sets(self) -> TeacherSets:
        s = self.sets
        return TeacherSets(C=np.array(s.C, dtype=float), c=np.array(s.c, dtype=float),
                           D=np.array(s.D, dtype=float), d=np.array(s.teacher_d or s.d, dtype=float),
                           A_d=np.array(s.d, dtype=float),
                           eta=float(s.eta), theta=float(self.patch.theta),
                           G=np.array(s.guard_C, dtype=float).reshape(-1, STATE_DIM),
                           g=np.array(s.guard_c, dtype=float).reshape(-1))

    def tau_min(self) -> float:
        """Theorem 2's horizon at the configured epsilon."""
        return tau_min(self.patch.chi, self.patch.alpha, self.patch.epsilon)


def resolve_profile(path_or_profile: str | Path | None) -> Path:
    """A YAML path, or a profile name (``default``/``teacher``, ``paper``/``teacher_paper``, or any
    ``<name>`` with ``config/<name>.yaml`` in this package)."""
    if path_or_profile is None:
        return CONFIG_DIR / PROFILES["default"]
    p = Path(path_or_profile)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    name = str(path_or_profile)
    path = CONFIG_DIR / PROFILES.get(name, f"{name}.yaml")
    if not path.is_file():
        known = ", ".join(sorted({k.removeprefix("teacher_") for k in PROFILES} - {"teacher"}))
        raise ConfigError(name, "<profile>", f"no teacher profile of that name (known: {known}; or a YAML path)")
    return path


def load_teacher_config(path_or_profile: str | Path | None = None, overrides: dict | None = None) -> TeacherConfig:
    """Load and validate a teacher profile (path or name; default: ``config/teacher.yaml``)."""
    return load_yaml(TeacherConfig, resolve_profile(path_or_profile), overrides)


# --------------------------------------------------------------------------------------------
# What the teacher hands to the coordinator every tick
# --------------------------------------------------------------------------------------------

@dataclass
class TeacherAction:
    """The teacher's candidate for one tick (``a_HA = F_k (e - e*)``, in A).

    ``certified`` is True only while the acting gain passed :func:`teacher.check_certificate` for the
    state its patch started from (or was adopted at) and (``lmi.void_on_exit`` not ``off``) the state has
    not left the gain's ellipsoid or S since (``level`` then starts with ``void:``); ``level`` names where
    the gain came from:
    ``solve`` (solved at this trigger), ``presolved`` (the solve-ahead worker's, checked here),
    ``last_verified``, ``default``, ``adopted`` (a background solve taken over mid-patch),
    ``best_uncertified:<origin>`` (no full certificate: the verified gain whose ellipsoid is closest to
    containing the state) or ``standstill`` (no verified gain). ``age_ticks`` is the current tick minus
    the tick of the state the gain was solved for.
    """

    action: np.ndarray
    certified: bool
    patch_active: bool
    patch_start: int | None
    age_ticks: int
    level: str
    e_star: np.ndarray
    tick: int = 0
    reason: str = ""
    robust: bool = False
    first_action: bool = False
    value: float = math.nan          # V = e^' P_k e^ of the current state in the patch's ellipsoid
    clipped: bool = False            # the action was clipped into A (only possible uncertified)
    patch_id: int = 0
