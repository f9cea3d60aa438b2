"""Coordinator: who acts, every tick (paper eq. 7-8, REFERENCE §3), ROS-free and solver-free.

* :class:`PatchSchedule` is the teaching-window state machine. The student acts by default. A patch
  starts at tick ``k`` when ``e(k-1)`` is in L and ``e(k)`` in S \\ L (the paper's trigger), and also
  when ``e(k)`` is already outside S or leaves L with no usable previous state (start-up). The teacher
  then acts for ``k .. k+tau-1`` without re-triggering; at ``k+tau`` it hands back if ``e`` is in L,
  else a new patch starts at once. Optionally (``early_handback``, off by default) it hands back
  earlier once ``e`` is well inside L. Optionally (``probation``, off by default) a student that drives
  ``e`` out of L again within a few ticks of a hand-back gets the robot back only after 1, 2, 4 ...
  more windows, each a new patch. The teacher runs its own copy on the same ``e`` stream, so both
  sides agree on when a patch starts without talking to each other.
* :class:`StudentAuthority` (``student_authority``, off by default; on in the ``wild`` profile): each
  quick re-trigger halves the student's action box (down to a floor), which grows back over the
  student's later ticks; a student action beyond it is clipped (reason ``student_limited``).
* :class:`Coordinator` adds the student checks (missing for more than ``hold_missing_ticks``, stale,
  non-finite, outside A: the teacher's action is applied instead; after ticks without a state estimate,
  ``state_gap``, the teacher acts on the first tick back; without the teacher's candidate where it is
  needed, ``teacher_missing``, the teacher's stand-still action, computed here from e and s) and writes
  a :class:`Decision`
  record every tick: mode, reason, e, e'Pe, both candidates, the applied action, patch age, the
  certified flag, counters and the source of the learning transition.

Pure and deterministic: the same inputs give the same decisions; no clocks, no solver, no ROS.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from rtl_common.config import load_yaml, spec
from rtl_common.sync import STAMP_TOLERANCE_S
from rtl_locomotion.teacher_model import (ACTION_DIM, REGION_INVALID, REGION_L, REGION_OUTSIDE,
                                          STATE_DIM, EarlyHandbackConfig, ProbationConfig,
                                          StudentAuthorityConfig, TeacherAction, TeacherConfig, TeacherSets,
                                          load_teacher_config, standstill_action)

CONFIG = Path(__file__).with_name("config") / "coordinator.yaml"

# Lyapunov matrix of the reward and the status (REFERENCE §4, from the reference implementation).
_P_DIAG = [140.6434, 134.7596, 134.7596, 49.641, 11.1111, 3.3058, 3.6008, 3.6394, 3.6394, 4.3232]
_P_COUPLE = {(0, 6): 5.3276, (1, 7): 6.6219, (2, 8): 6.622, (3, 9): 6.8662}


def _reference_p() -> list[list[float]]:
    p = [[0.0] * STATE_DIM for _ in range(STATE_DIM)]
    for i, v in enumerate(_P_DIAG):
        p[i][i] = v
    for (i, j), v in _P_COUPLE.items():
        p[i][j] = p[j][i] = v
    return p


# Modes, sources and reasons (strings, so they go straight into status messages and logs).
MODE_STUDENT, MODE_TEACHER = "student", "teacher"
SOURCE_STUDENT, SOURCE_TEACHER, SOURCE_STANDSTILL = "student", "teacher", "standstill"
R_STUDENT = "student"                         # student in charge, its action valid
R_HELD = "student_held"                       # student action missing for <= hold_missing_ticks: last one reused
R_MISSING = "student_missing"
R_STALE = "student_stale"
R_NONFINITE = "student_nonfinite"
R_OUTSIDE_A = "student_outside_A"
R_LIMITED = "student_limited"                 # the student's action clipped to its reduced authority
R_TRIGGER = "trigger_entered_margin"          # e(k-1) in L, e(k) in S \ L (paper)
R_TRIGGER_OUTSIDE = "trigger_outside_S"       # e(k) outside S
R_TRIGGER_NO_PREV = "trigger_margin_no_prev"  # e(k) in S \ L with no usable e(k-1) (start-up)
R_WINDOW = "teacher_window"                   # inside the teaching window
R_REPATCH = "repatch"                         # window over, e still outside L: new patch at once
R_HANDBACK = "handback"                       # window over, e in L
R_EARLY = "early_handback"
R_PROBATION = "probation"                     # window over, e in L, but the student is on probation: new patch
R_INVALID_STATE = "state_invalid"             # e non-finite: the teacher's (stand-still) action
R_STATE_GAP = "state_gap"                     # ticks without a state estimate before this one: the teacher acts
TRIGGER_REASONS = (R_TRIGGER, R_TRIGGER_OUTSIDE, R_TRIGGER_NO_PREV)
BAD_STUDENT_REASONS = (R_MISSING, R_STALE, R_NONFINITE, R_OUTSIDE_A)


@dataclass
class ScheduleStep:
    """One tick of the teaching-window state machine."""

    mode: str                    # student | teacher
    new_patch: bool              # a patch starts at this tick (trigger or re-patch)
    reason: str                  # see the R_* constants ("" for a plain student tick)
    region: str                  # L | S\L | outside_S | invalid
    window_start: int | None     # first tick of the current window (teacher mode)
    window_end: int | None       # first tick after it (the teacher acts on [start, end))


class PatchSchedule:
    """Trigger / window / re-patch / hand-back logic, shared by the coordinator and the teacher."""

    def __init__(self, sets: TeacherSets, tau: int, early: EarlyHandbackConfig | None = None,
                 probation: ProbationConfig | None = None) -> None:
        self.sets = sets
        self.tau = int(tau)
        self.early = early or EarlyHandbackConfig()
        self.probation = probation or ProbationConfig()
        self.reset()

    @classmethod
    def from_config(cls, tcfg: TeacherConfig) -> "PatchSchedule":
        """The schedule of a teacher profile (the teacher and the coordinator each build theirs so)."""
        return cls(tcfg.teacher_sets(), tcfg.patch.tau, tcfg.early_handback, tcfg.probation)

    @staticmethod
    def inputs(tcfg: TeacherConfig) -> dict[str, object]:
        """What of a teacher profile decides when patches start and end: two profiles with equal inputs
        give the same schedule on the same ``e`` stream."""
        sets = asdict(tcfg.sets)
        return {"sets": {k: sets[k] for k in ("C", "c", "eta", "guard_C", "guard_c")}, "tau": tcfg.patch.tau,
                "early_handback": asdict(tcfg.early_handback), "probation": asdict(tcfg.probation)}

    def reset(self) -> None:
        self.active = False
        self.start: int | None = None
        self.end: int | None = None
        self.prev_region: str | None = None
        self.last_handback: int | None = None
        self.probation_level = 0      # windows owed after the latest quick re-trigger (0: none)
        self.extra_windows = 0        # of those, still to come
        self.quick_trigger = False    # the latest patch from student mode came within quick_ticks of a hand-back

    def _on_student_trigger(self, tick: int) -> None:
        """A patch starts from student mode: quick after the last hand-back -> probation (doubling)."""
        pr = self.probation
        self.quick_trigger = self.last_handback is not None and tick - self.last_handback <= pr.quick_ticks
        quick = pr.enabled and self.quick_trigger
        self.probation_level = min(max(1, 2 * self.probation_level), pr.max_windows) if quick else 0
        self.extra_windows = self.probation_level

    def _begin(self, tick: int, reason: str, region: str) -> ScheduleStep:
        self.active, self.start, self.end = True, tick, tick + self.tau
        return ScheduleStep(MODE_TEACHER, True, reason, region, self.start, self.end)

    def update(self, tick: int, e: np.ndarray) -> ScheduleStep:
        """Advance to ``tick`` with the tracking error ``e`` (10)."""
        region = self.sets.region(e)
        prev, self.prev_region = self.prev_region, region
        if region == REGION_INVALID:
            # nothing can be decided on a broken state: keep the window as it is, flag the tick
            mode = MODE_TEACHER if self.active else MODE_STUDENT
            return ScheduleStep(mode, False, R_INVALID_STATE, region, self.start, self.end)
        if self.active:
            assert self.start is not None and self.end is not None
            if tick < self.end:
                if (self.early.enabled and self.extra_windows == 0 and tick - self.start >= self.early.min_ticks
                        and bool(np.all(self.sets.rows(e) <= self.early.level * self.sets.eta))
                        and self.sets.guard_ok(e)):
                    self.active = False
                    self.last_handback = tick
                    return ScheduleStep(MODE_STUDENT, False, R_EARLY, region, None, None)
                return ScheduleStep(MODE_TEACHER, False, R_WINDOW, region, self.start, self.end)
            if region == REGION_L:
                if self.extra_windows > 0:
                    self.extra_windows -= 1
                    return self._begin(tick, R_PROBATION, region)
                self.active = False
                self.last_handback = tick
                return ScheduleStep(MODE_STUDENT, False, R_HANDBACK, region, None, None)
            return self._begin(tick, R_REPATCH, region)
        if region == REGION_L:
            return ScheduleStep(MODE_STUDENT, False, "", region, None, None)
        self._on_student_trigger(tick)
        if region == REGION_OUTSIDE:
            return self._begin(tick, R_TRIGGER_OUTSIDE, region)
        return self._begin(tick, R_TRIGGER if prev == REGION_L else R_TRIGGER_NO_PREV, region)


class StudentAuthority:
    """The fraction of A's per-component bounds the student may use (see :class:`StudentAuthorityConfig`)."""

    def __init__(self, cfg: StudentAuthorityConfig, sets: TeacherSets, period_s: float) -> None:
        self.cfg = cfg
        self.bounds = sets.action_limits()            # elementwise bounds of A (inf: unconstrained)
        # per student tick: from min_fraction back to 1 in recovery_s
        self.regain = (1.0 / cfg.min_fraction) ** (period_s / cfg.recovery_s)
        self.reset()

    def reset(self) -> None:
        self.fraction = 1.0

    def on_quick_trigger(self) -> bool:
        """A quick re-trigger: cut the authority; False (nothing done) when the option is off."""
        if self.cfg.enabled:
            self.fraction = max(self.cfg.min_fraction, self.fraction * self.cfg.cut)
        return self.cfg.enabled

    def apply(self, a: np.ndarray) -> tuple[np.ndarray, bool]:
        """The student's action within its authority (and whether it was clipped); one student tick."""
        if not self.cfg.enabled:
            return a, False
        lim = self.bounds * self.fraction
        out = np.minimum(np.maximum(a, -lim), lim)
        self.fraction = min(1.0, self.fraction * self.regain)
        return out, bool(np.any(out != a))


# --------------------------------------------------------------------------------------------
# Coordinator
# --------------------------------------------------------------------------------------------

@dataclass
class CoordinatorConfig:
    """Student checks and the status record (``config/coordinator.yaml``)."""

    stale_after_s: float = spec(0.03, gt=0.0, le=10.0,
                                doc="a student action stamped more than this before the tick time is stale, s")
    hold_missing_ticks: int = spec(1, ge=0, le=100,
                                   doc="a missing student action is replaced by its last value for this many ticks")
    P: list[list[float]] = spec(default_factory=_reference_p, ge=-1e6, le=1e6,
                                doc="10x10 matrix of e'Pe in the status (REFERENCE §4)")

    def validate(self) -> None:
        if len(self.P) != STATE_DIM or any(len(r) != STATE_DIM for r in self.P):
            raise ValueError(f"P must be {STATE_DIM}x{STATE_DIM}")
        p = np.array(self.P)
        if not np.allclose(p, p.T):
            raise ValueError("P must be symmetric")


def load_coordinator_config(path: str | Path | None = None, overrides: dict | None = None) -> CoordinatorConfig:
    """Load the coordinator parameters (default: the package's ``config/coordinator.yaml``)."""
    return load_yaml(CoordinatorConfig, path or CONFIG, overrides)


@dataclass
class Decision:
    """Everything the coordinator decided at one tick (published as status; logged)."""

    tick: int
    t: float
    mode: str                            # student | teacher (who is in charge by the schedule)
    source: str                          # student | teacher | standstill: who produced the applied action
    reason: str                          # why (R_* constants; a student tick in charge: "student")
    region: str                          # L | S\L | outside_S | invalid
    e: np.ndarray
    ePe: float                           # e' P e with the status matrix P
    student_action: np.ndarray | None
    teacher_action: np.ndarray | None
    applied: np.ndarray
    new_patch: bool
    window_start: int | None
    window_end: int | None
    patch_age: int | None                # teacher gain age in ticks (None if no teacher candidate)
    certified: bool                      # the applied action comes from a certified teacher gain
    teacher_level: str                   # TeacherAction.level ("" without a teacher candidate)
    teacher_in_sync: bool                # teacher's patch start equals the coordinator's window
    authority: float = 1.0               # fraction of A's bounds the student's action was held to (student ticks)
    counters: dict[str, int] = field(default_factory=dict)

    @property
    def transition_source(self) -> str:
        """Source of the learning transition that starts at this tick: ``student`` or ``teacher``."""
        return SOURCE_STUDENT if self.source == SOURCE_STUDENT else SOURCE_TEACHER


def _finite_action(a: object) -> np.ndarray | None:
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return None
    if arr.shape != (ACTION_DIM,) or not np.all(np.isfinite(arr)):
        return None
    return arr


def _raw_action(a: object) -> np.ndarray | None:
    """The candidate as received, for the record (None if it is not a 6-vector of numbers)."""
    try:
        arr = np.array(a, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == (ACTION_DIM,) else None


class Coordinator:
    """Switches between student and teacher; see the module docstring."""

    def __init__(self, cfg: CoordinatorConfig | None = None, teacher_cfg: TeacherConfig | None = None) -> None:
        self.cfg = cfg or CoordinatorConfig()
        self.teacher_cfg = teacher_cfg or load_teacher_config()
        self.sets = self.teacher_cfg.teacher_sets()
        self.schedule = PatchSchedule.from_config(self.teacher_cfg)
        self.authority = StudentAuthority(self.teacher_cfg.student_authority, self.sets,
                                          self.teacher_cfg.model.period)
        self.P = np.array(self.cfg.P, dtype=float)
        self.counters: Counter[str] = Counter()
        self._last_student: np.ndarray | None = None
        self._missing = 0
        self._last_tick: int | None = None

    def reset(self) -> None:
        self.schedule.reset()
        self.authority.reset()
        self.counters.clear()
        self._last_student = None
        self._missing = 0
        self._last_tick = None

    def _student(self, t: float, action: object, stamp: float | None) -> tuple[np.ndarray | None, str]:
        """The student's action if usable, else None and the reason. A sound action stamped with another
        tick (the previous one, not yet stale; or already the next one) is not this tick's: this tick's is
        missing, and held like any missing action. Only the last tick's accepted action is ever held: a
        rejected one leaves nothing to hold."""
        arr = _finite_action(action)
        if (arr is not None and stamp is not None and math.isfinite(float(stamp)) and self.sets.in_A(arr)
                and STAMP_TOLERANCE_S < abs(t - float(stamp)) and t - float(stamp) <= self.cfg.stale_after_s):
            action = None
        if action is None:
            self._missing += 1
            if self._missing <= self.cfg.hold_missing_ticks and self._last_student is not None:
                return self._last_student, R_HELD
            return None, R_MISSING
        self._missing = 0
        self._last_student = None
        if arr is None:
            return None, R_NONFINITE
        if stamp is not None and (not math.isfinite(float(stamp)) or t - float(stamp) > self.cfg.stale_after_s):
            return None, R_STALE
        if not self.sets.in_A(arr):
            return None, R_OUTSIDE_A
        self._last_student = arr
        return arr, R_STUDENT

    def step(self, tick: int, t: float, e: np.ndarray, s: np.ndarray | None, student_action: object,
             student_stamp: float | None,
             teacher_action: TeacherAction | Callable[[], TeacherAction] | None) -> Decision:
        """Decide the action for ``tick`` (time ``t``, s) from the error ``e``, the state ``s`` (for the
        record only), the student's candidate (``None`` if none arrived; ``student_stamp`` its time,
        ``None`` when unstamped, e.g. in-process) and the teacher's candidate.

        The teacher's candidate may be deferred (a function returning it, ``Teacher.step(...,
        defer_standby=True)``): it is then called only on ticks where the teacher is in charge or its
        action is applied, and the record of the other ticks has no teacher candidate."""
        e = np.asarray(e, dtype=float).reshape(-1) if e is not None else np.full(STATE_DIM, np.nan)
        ev = self.schedule.update(tick, e)
        c = self.counters
        c["ticks"] += 1
        if ev.new_patch:
            c["patches"] += 1
            c[ev.reason] += 1
            if ev.reason in TRIGGER_REASONS and self.schedule.quick_trigger and self.authority.on_quick_trigger():
                c["authority_cuts"] += 1
        elif ev.reason in (R_HANDBACK, R_EARLY, R_INVALID_STATE):
            c[ev.reason] += 1
        student, s_reason = self._student(t, student_action, student_stamp)
        gap = 0 if self._last_tick is None else int(tick) - self._last_tick - 1
        self._last_tick = int(tick)
        if gap > 0:                      # the estimator skipped ticks: when in doubt, the teacher acts
            c["state_gaps"] += 1
            c["state_gap_ticks"] += gap

        use_teacher = ev.mode == MODE_TEACHER or ev.reason == R_INVALID_STATE or student is None or gap > 0
        if callable(teacher_action):     # deferred: computed only where it is needed
            teacher_action = teacher_action() if use_teacher else None
        t_arr = _finite_action(teacher_action.action) if teacher_action is not None else None
        if ev.mode == MODE_TEACHER:
            reason = ev.reason
        elif ev.reason == R_INVALID_STATE:
            reason = R_INVALID_STATE
        else:
            reason = s_reason
            if s_reason in BAD_STUDENT_REASONS:
                c[s_reason] += 1
            elif s_reason == R_HELD:
                c[R_HELD] += 1
        if ev.reason in (R_HANDBACK, R_EARLY) and not use_teacher:
            reason = f"{ev.reason}+{s_reason}" if s_reason != R_STUDENT else ev.reason
        if gap > 0:
            reason = R_STATE_GAP if reason in (R_STUDENT, R_HANDBACK, R_EARLY) else f"{reason}+{R_STATE_GAP}"

        certified = False
        authority = 1.0
        if use_teacher:
            if t_arr is None:            # no usable teacher action: its last resort, computed here
                applied = standstill_action(e, s, self.teacher_cfg.standstill, self.sets)
                source = SOURCE_STANDSTILL
                reason = f"{reason}+teacher_missing"
                c["teacher_missing"] += 1
            else:
                if not self.sets.in_A(t_arr):
                    t_arr = self.sets.clip_action(t_arr)
                    c["teacher_clipped"] += 1
                applied, source = t_arr, SOURCE_TEACHER
                certified = bool(teacher_action.certified)  # type: ignore[union-attr]
                c["teacher_ticks"] += 1
                c["certified_ticks" if certified else "uncertified_ticks"] += 1
        else:
            assert student is not None
            authority = self.authority.fraction
            applied, limited = self.authority.apply(student)
            source = SOURCE_STUDENT
            c["student_ticks"] += 1
            if limited:
                reason = R_LIMITED if reason == R_STUDENT else f"{reason}+{R_LIMITED}"
                c[R_LIMITED] += 1
        in_sync = True
        if ev.mode == MODE_TEACHER and teacher_action is not None:
            in_sync = teacher_action.patch_active and teacher_action.patch_start == ev.window_start
            if not in_sync:
                c["teacher_out_of_sync"] += 1
        epe = float(e @ self.P @ e) if np.all(np.isfinite(e)) and e.shape == (STATE_DIM,) else math.nan
        return Decision(
            tick=int(tick), t=float(t), mode=ev.mode,
            source=source, reason=reason, region=ev.region, e=e.copy(), ePe=epe,
            student_action=_raw_action(student_action),
            teacher_action=t_arr, applied=np.array(applied, dtype=float), new_patch=ev.new_patch,
            window_start=ev.window_start, window_end=ev.window_end,
            patch_age=None if teacher_action is None else int(teacher_action.age_ticks),
            certified=certified, teacher_level="" if teacher_action is None else teacher_action.level,
            teacher_in_sync=in_sync, authority=authority, counters=dict(c))
