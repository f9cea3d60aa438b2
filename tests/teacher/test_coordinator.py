"""Coordinator: every transition of the teaching window and every bad-student case (pure, no solver)."""
from __future__ import annotations

import numpy as np
import pytest

from rtl_locomotion import coordinator as co
from rtl_locomotion.coordinator import Coordinator, CoordinatorConfig, PatchSchedule, load_coordinator_config
from rtl_locomotion.teacher_model import TeacherAction, load_teacher_config

TAU = 5
TCFG = load_teacher_config("default", {"patch": {"chi": 0.15, "alpha": 0.5, "tau": TAU, "epsilon": 3.0,
                                                 "theta": 0.85}, "worker": {"mode": "off"}})
STUDENT = np.array([0.1, 0.0, -0.2, 0.0, 0.3, 0.0])
TEACHER = np.array([-1.0, 0.0, -2.0, 0.5, 0.0, 0.0])


def e_with(h: float = 0.0, vx: float = 0.0) -> np.ndarray:
    e = np.zeros(10)
    e[0], e[4] = h, vx
    return e


IN_L = e_with(0.05)
MARGIN = e_with(0.12)          # |e_h| in (0.105, 0.15]
OUTSIDE = e_with(0.2)


class Feed:
    """Drives a coordinator with a teacher stub that follows its own schedule (as the real one does)."""

    def __init__(self, cfg: CoordinatorConfig | None = None, tcfg=TCFG) -> None:  # noqa: ANN001
        self.c = Coordinator(cfg or CoordinatorConfig(), tcfg)
        self.sched = PatchSchedule.from_config(tcfg)
        self.tick = 0

    def __call__(self, e: np.ndarray, student=STUDENT, stamp: float | None = None,  # noqa: ANN001
                 teacher: np.ndarray | None = TEACHER, certified: bool = True) -> co.Decision:
        ev = self.sched.update(self.tick, e)
        ta = None
        if teacher is not None:
            ta = TeacherAction(action=teacher, certified=certified, patch_active=ev.mode == "teacher",
                               patch_start=ev.window_start, age_ticks=0, level="solve", e_star=0.15 * e,
                               tick=self.tick)
        t = 0.02 * self.tick
        d = self.c.step(self.tick, t, e, None, student, t if stamp is None else stamp, ta)
        self.tick += 1
        return d


def test_config_loads_and_validates() -> None:
    cfg = load_coordinator_config()
    assert cfg.stale_after_s == pytest.approx(0.03) and cfg.hold_missing_ticks == 1
    assert np.allclose(np.array(cfg.P), np.array(cfg.P).T)
    with pytest.raises(ValueError, match="symmetric"):
        load_coordinator_config(overrides={"P": [[1.0 if i == j else (1.0 if (i, j) == (0, 1) else 0.0)
                                                  for j in range(10)] for i in range(10)]})


def test_student_acts_by_default() -> None:
    f = Feed()
    for _ in range(5):
        d = f(IN_L)
        assert d.mode == "student" and d.source == "student" and d.reason == co.R_STUDENT
        assert np.array_equal(d.applied, STUDENT) and d.transition_source == "student"
    assert d.counters["student_ticks"] == 5 and d.counters.get("patches", 0) == 0
    assert d.ePe == pytest.approx(float(IN_L @ np.array(CoordinatorConfig().P) @ IN_L))


def test_trigger_from_L_into_margin_and_window_without_retrigger() -> None:
    f = Feed()
    f(IN_L)
    d = f(MARGIN)
    assert d.new_patch and d.reason == co.R_TRIGGER and d.mode == "teacher"
    assert np.array_equal(d.applied, TEACHER) and d.transition_source == "teacher"
    assert (d.window_start, d.window_end) == (1, 1 + TAU) and d.teacher_in_sync
    # inside the window: no re-trigger, whatever e does (back in L, margin, outside S)
    for e in (IN_L, MARGIN, OUTSIDE, IN_L):
        d = f(e)
        assert d.mode == "teacher" and not d.new_patch and d.reason == co.R_WINDOW
        assert np.array_equal(d.applied, TEACHER)
    assert d.counters["patches"] == 1


def test_trigger_when_already_outside_S() -> None:
    f = Feed()
    f(IN_L)
    d = f(OUTSIDE)
    assert d.new_patch and d.reason == co.R_TRIGGER_OUTSIDE and d.region == "outside_S"
    assert np.array_equal(d.applied, TEACHER)


def test_trigger_without_previous_state() -> None:
    d = Feed()(MARGIN)
    assert d.new_patch and d.reason == co.R_TRIGGER_NO_PREV


def test_repatch_at_window_end_if_outside_L_then_handback() -> None:
    f = Feed()
    f(IN_L)
    f(MARGIN)                                  # tick 1: window [1, 6)
    for _ in range(TAU - 1):
        f(MARGIN)                              # ticks 2..5
    d = f(MARGIN)                              # tick 6: still outside L -> new patch at once
    assert d.new_patch and d.reason == co.R_REPATCH and (d.window_start, d.window_end) == (6, 6 + TAU)
    for _ in range(TAU - 1):
        f(IN_L)
    d = f(IN_L)                                # tick 11: window over, in L -> student
    assert d.mode == "student" and d.reason == co.R_HANDBACK and np.array_equal(d.applied, STUDENT)
    d = f(IN_L)
    assert d.reason == co.R_STUDENT
    assert d.counters[co.R_REPATCH] == 1 and d.counters[co.R_HANDBACK] == 1 and d.counters["patches"] == 2


def _patch_then_handback(f: Feed, quiet_ticks: int) -> list[co.Decision]:
    """``quiet_ticks`` student ticks in L, then e enters the margin once and is back in L at once: the
    decisions until the student is in charge again (the trigger tick first)."""
    for _ in range(quiet_ticks):
        assert f(IN_L).mode == "student"
    out = [f(MARGIN)]
    assert out[0].new_patch and out[0].reason == co.R_TRIGGER
    while True:
        out.append(f(IN_L))
        if out[-1].mode == "student":
            return out


def test_probation_option_keeps_teaching_after_quick_retriggers() -> None:
    """A trigger within quick_ticks of a hand-back owes 1, then 2, 4 ... more windows (each a new patch,
    reason probation), capped at max_windows; a trigger after a longer student spell owes none."""
    tcfg = load_teacher_config("default", {"patch": {"chi": 0.15, "alpha": 0.5, "tau": TAU, "epsilon": 3.0,
                                                     "theta": 0.85},
                                           "probation": {"enabled": True, "quick_ticks": 3, "max_windows": 3}})
    f = Feed(tcfg=tcfg)
    f(IN_L)

    def windows(decisions: list[co.Decision]) -> list[str]:
        return [d.reason for d in decisions if d.new_patch]

    assert windows(_patch_then_handback(f, 0)) == [co.R_TRIGGER]                       # the first: none owed
    assert windows(_patch_then_handback(f, 2)) == [co.R_TRIGGER, co.R_PROBATION]       # quick: 1 more
    run = _patch_then_handback(f, 2)                                                   # quick again: 2 more
    assert windows(run) == [co.R_TRIGGER] + [co.R_PROBATION] * 2
    assert len(run) == 3 * TAU + 1 and all(d.mode == "teacher" for d in run[:-1])
    assert run[-1].reason == co.R_HANDBACK
    assert windows(_patch_then_handback(f, 1)) == [co.R_TRIGGER] + [co.R_PROBATION] * 3   # 4, capped at 3
    assert windows(_patch_then_handback(f, 5)) == [co.R_TRIGGER]                       # a longer spell: reset
    assert windows(_patch_then_handback(f, 3)) == [co.R_TRIGGER]                       # 4 ticks after: not quick
    assert windows(_patch_then_handback(f, 2)) == [co.R_TRIGGER, co.R_PROBATION]       # quick again: 1
    d = run[-1]
    assert d.counters[co.R_PROBATION] >= 3 and d.counters["patches"] >= 6
    # the teacher's own schedule (the stub's copy) agreed on every window
    assert d.counters.get("teacher_out_of_sync", 0) == 0
    # off by default: the same quick re-trigger is handed back after its one window
    g = Feed()
    g(IN_L)
    _patch_then_handback(g, 0)
    assert windows(_patch_then_handback(g, 1)) == [co.R_TRIGGER]
    assert not load_teacher_config("default").probation.enabled


def test_student_authority_option_cuts_after_quick_retriggers_and_grows_back() -> None:
    """Each quick re-trigger (within probation.quick_ticks of a hand-back; probation itself off) multiplies
    the student's authority by cut, down to min_fraction; on student ticks its action is clipped to that
    fraction of A's bounds (reason student_limited) and the authority grows back to 1 over recovery_s of
    student ticks. The teacher's actions are never limited."""
    tcfg = load_teacher_config("default", {"patch": {"chi": 0.15, "alpha": 0.5, "tau": TAU, "epsilon": 3.0,
                                                     "theta": 0.85},
                                           "probation": {"quick_ticks": 3},
                                           "student_authority": {"enabled": True, "cut": 0.5,
                                                                 "min_fraction": 0.25, "recovery_s": 0.1}})
    f = Feed(tcfg=tcfg)
    lim = f.c.sets.action_limits()
    assert np.all(np.isfinite(lim))
    big = 0.9 * lim
    regain = 4.0 ** (0.02 / 0.1)                 # (1 / min_fraction) ** (period / recovery_s)

    def handed_back(quiet: int) -> co.Decision:
        """``quiet`` student ticks in L, a trigger, the window (the teacher's action), then the hand-back."""
        for _ in range(quiet):
            f(IN_L, student=big)
        d = f(MARGIN, student=big)
        assert d.new_patch and d.reason == co.R_TRIGGER
        while d.mode == "teacher" or d.new_patch:
            np.testing.assert_array_equal(d.applied, TEACHER)        # the teacher is never limited
            d = f(IN_L, student=big)
        return d

    d = f(IN_L, student=big)
    assert d.reason == co.R_STUDENT and d.authority == 1.0
    np.testing.assert_array_equal(d.applied, big)
    d = handed_back(0)                           # the first trigger: no hand-back before it, not quick
    assert d.reason == co.R_HANDBACK and d.authority == 1.0
    np.testing.assert_array_equal(d.applied, big)
    d = handed_back(0)                           # 1 tick after a hand-back: quick, authority halves
    assert d.reason == f"{co.R_HANDBACK}+{co.R_LIMITED}" and d.authority == pytest.approx(0.5)
    np.testing.assert_allclose(d.applied, 0.5 * lim)
    fractions = [0.5 * regain, 0.5 * regain ** 2]
    for frac in fractions:                       # it grows back tick by tick
        d = f(IN_L, student=big)
        assert d.reason == co.R_LIMITED and d.authority == pytest.approx(frac)
        np.testing.assert_allclose(d.applied, frac * lim)
    d = f(IN_L, student=big)                     # 0.5 * regain**3 > 1: full authority again
    assert d.reason == co.R_STUDENT and d.authority == 1.0 < 0.5 * regain ** 3
    np.testing.assert_array_equal(d.applied, big)
    small = 0.1 * lim
    d = handed_back(0)                           # 4 ticks after the last hand-back: not quick
    assert d.authority == 1.0
    for _ in range(3):                           # quick re-triggers: 0.5, 0.33 (0.5 x regain x 0.5), the floor
        d = handed_back(0)
    assert d.authority == pytest.approx(0.25)
    np.testing.assert_allclose(d.applied, 0.25 * lim)
    d = f(IN_L, student=small)                   # within the authority: applied as it is
    assert d.reason == co.R_STUDENT
    np.testing.assert_array_equal(d.applied, small)
    assert d.counters["authority_cuts"] == 4 and d.counters[co.R_LIMITED] == 6
    # off by default: the same quick re-trigger leaves the student's action as it is
    g = Feed()
    g(IN_L, student=big)
    for _ in range(2):
        d = g(MARGIN, student=big)
        while d.mode == "teacher" or d.new_patch:
            d = g(IN_L, student=big)
        np.testing.assert_array_equal(d.applied, big)
    assert "authority_cuts" not in d.counters
    assert not load_teacher_config("default").student_authority.enabled
    assert load_teacher_config("wild").student_authority.enabled


def test_early_handback_option() -> None:
    tcfg = load_teacher_config("default", {"patch": {"chi": 0.15, "alpha": 0.5, "tau": 20, "epsilon": 3.0,
                                                     "theta": 0.85},
                                           "early_handback": {"enabled": True, "min_ticks": 3, "level": 0.8}})
    f = Feed(tcfg=tcfg)
    f(IN_L)
    f(MARGIN)                                  # window starts at tick 1
    d = f(IN_L)                                # 1 tick in: below min_ticks
    assert d.mode == "teacher"
    f(IN_L)
    d = f(IN_L)                                # tick 4: 3 ticks in, well inside L -> hand back early
    assert d.mode == "student" and d.reason == co.R_EARLY
    # off by default
    assert not load_teacher_config("default").early_handback.enabled


def test_missing_student_held_one_tick_then_teacher() -> None:
    f = Feed()
    f(IN_L)
    d = f(IN_L, student=None)
    assert d.reason == co.R_HELD and d.source == "student" and np.array_equal(d.applied, STUDENT)
    d = f(IN_L, student=None)
    assert d.reason == co.R_MISSING and d.source == "teacher" and np.array_equal(d.applied, TEACHER)
    assert d.mode == "student" and not d.new_patch           # a replaced tick does not open a window
    d = f(IN_L)
    assert d.reason == co.R_STUDENT
    # missing from the very first tick: nothing to hold
    d = Feed()(IN_L, student=None)
    assert d.reason == co.R_MISSING and np.array_equal(d.applied, TEACHER)
    # after a rejected action there is nothing to hold either: not even the accepted one before it
    for bad, reason in ((np.full(6, np.nan), co.R_NONFINITE), (np.array([0, 0, 10.5, 0, 0, 0]), co.R_OUTSIDE_A)):
        f = Feed()
        f(IN_L)
        assert f(IN_L, student=bad).reason == reason
        d = f(IN_L, student=None)
        assert d.reason == co.R_MISSING and np.array_equal(d.applied, TEACHER)
    # an unsound action stamped one tick back is rejected as such, not taken for a missing one
    f = Feed()
    f(IN_L)
    d = f(IN_L, student=np.full(6, np.nan), stamp=0.0)
    assert d.reason == co.R_NONFINITE and np.array_equal(d.applied, TEACHER)


@pytest.mark.parametrize("student, stamp, reason", [
    (np.array([np.nan, 0, 0, 0, 0, 0]), None, co.R_NONFINITE),
    (np.array([0, 0, np.inf, 0, 0, 0]), None, co.R_NONFINITE),
    (np.zeros(5), None, co.R_NONFINITE),
    (np.array([0, 0, 10.5, 0, 0, 0]), None, co.R_OUTSIDE_A),
    (np.array([0, 0, 0, 0, 0, -25.0]), None, co.R_OUTSIDE_A),
    (STUDENT, -1.0, co.R_STALE),
])
def test_bad_student_replaced_by_teacher(student, stamp, reason) -> None:  # noqa: ANN001
    f = Feed()
    f(IN_L)
    d = f(IN_L, student=student, stamp=stamp)
    assert d.reason == reason and d.source == "teacher" and np.array_equal(d.applied, TEACHER)
    assert d.counters[reason] == 1 and d.transition_source == "teacher"


def test_fresh_stamp_is_not_stale_and_unstamped_in_process() -> None:
    f = Feed()
    d = f(IN_L, stamp=0.0 - 0.02)              # one period old, first tick: not stale, but nothing to hold
    assert d.reason == co.R_MISSING and d.source == "teacher"
    d = f(IN_L)
    assert d.reason == co.R_STUDENT
    # the previous tick's action again (the student skipped this one): held for one tick, not "student"
    d = f(IN_L, stamp=0.02 * (f.tick - 1))
    assert d.reason == co.R_HELD and d.source == "student" and np.array_equal(d.applied, STUDENT)
    # already the next tick's action (its error overtook this tick's decision): not this tick's either
    assert f(IN_L).reason == co.R_STUDENT
    d = f(IN_L, student=STUDENT * 2, stamp=0.02 * (f.tick + 1))
    assert d.reason == co.R_HELD and np.array_equal(d.applied, STUDENT)
    c = Coordinator(CoordinatorConfig(), TCFG)
    d = c.step(0, 100.0, IN_L, None, STUDENT, None, None)   # no stamp: not checked
    assert d.reason == co.R_STUDENT


def test_missing_teacher_action_gives_standstill_never_raises() -> None:
    f = Feed()
    f(IN_L)
    d = f(MARGIN, teacher=None)
    # the teacher's stand-still, computed by the coordinator: here only the height row acts (s = e)
    kp_h = TCFG.standstill.kp_h
    assert d.mode == "teacher" and d.source == "standstill" and "teacher_missing" in d.reason
    np.testing.assert_allclose(d.applied, [0.0, 0.0, -kp_h * MARGIN[0], 0.0, 0.0, 0.0])
    assert d.counters["teacher_missing"] == 1
    # with the state: stop the walk, level the trunk (a moving, rolled robot), clipped into A
    s = np.zeros(10)
    s[0], s[1], s[4], s[7] = 0.3, 0.1, 0.4, -0.2          # h, roll, vx, wx
    c = TCFG.standstill
    d = f.c.step(f.tick, 0.02 * f.tick, MARGIN, s, STUDENT, 0.02 * f.tick, None)
    np.testing.assert_allclose(d.applied, [-c.kd_v * 0.4, 0.0, -c.kp_h * MARGIN[0],
                                           -c.kp_rp * 0.1 + c.kd_w * 0.2, 0.0, 0.0])
    f.tick += 1
    d = f(np.full(10, np.nan), teacher=None)               # never a NaN, never an exception
    assert np.all(np.isfinite(d.applied)) and d.source == "standstill"
    d = f(MARGIN, teacher=np.array([0, 0, 50.0, 0, 0, 0]))   # outside A: clipped
    assert d.applied[2] == pytest.approx(10.0) and d.counters["teacher_clipped"] == 1


def test_invalid_state_uses_teacher_and_keeps_window() -> None:
    f = Feed()
    f(IN_L)
    bad = IN_L.copy()
    bad[3] = np.nan
    d = f(bad)
    assert d.reason == co.R_INVALID_STATE and d.source == "teacher" and np.isnan(d.ePe)
    d = f(MARGIN)                                # after an invalid tick: trigger (no usable prev)
    assert d.new_patch and d.reason == co.R_TRIGGER_NO_PREV


def test_uncertified_teacher_ticks_counted_and_flag() -> None:
    f = Feed()
    f(IN_L)
    d = f(MARGIN, certified=False)
    assert not d.certified and d.counters["uncertified_ticks"] == 1
    d = f(MARGIN)
    assert d.certified and d.counters["certified_ticks"] == 1


def test_out_of_sync_teacher_counted() -> None:
    c = Coordinator(CoordinatorConfig(), TCFG)
    c.step(0, 0.0, IN_L, None, STUDENT, None, None)
    ta = TeacherAction(action=TEACHER, certified=True, patch_active=True, patch_start=0, age_ticks=0,
                       level="solve", e_star=np.zeros(10))
    d = c.step(1, 0.02, MARGIN, None, STUDENT, None, ta)
    assert not d.teacher_in_sync and d.counters["teacher_out_of_sync"] == 1


def test_deterministic_given_inputs() -> None:
    rng = np.random.default_rng(3)
    seq = [(e_with(rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 0.5)),
            rng.uniform(-12, 12, 6) if rng.random() > 0.2 else None) for _ in range(300)]
    runs = []
    for _ in range(2):
        f = Feed()
        runs.append([(d.mode, d.reason, tuple(d.applied)) for d in (f(e, student=a) for e, a in seq)])
    assert runs[0] == runs[1]


def test_ticks_without_a_state_estimate_hand_the_first_tick_back_to_the_teacher() -> None:
    f = Feed()
    f(IN_L)
    f(IN_L)
    f.tick += 25                               # the estimator published nothing for 25 ticks (0.5 s)
    d = f(IN_L)
    assert d.reason == co.R_STATE_GAP and d.source == "teacher" and np.array_equal(d.applied, TEACHER)
    assert d.counters["state_gaps"] == 1 and d.counters["state_gap_ticks"] == 25
    d = f(IN_L)                                # the next tick is consecutive: the student again
    assert d.reason == co.R_STUDENT and d.source == "student"
    f.tick += 3
    d = f(OUTSIDE)                             # a gap that ends outside S: the trigger, named with the gap
    assert d.mode == "teacher" and d.reason == f"{co.R_TRIGGER_OUTSIDE}+{co.R_STATE_GAP}"


def test_deferred_teacher_candidate_is_computed_only_where_it_is_applied() -> None:
    """The fast loop passes the teacher's standby candidate as a function (Teacher.step(defer_standby)):
    the coordinator calls it on the ticks where the teacher acts, and there only; the applied
    actions are those of the same run with the candidate given outright."""
    calls: list[int] = []

    def deferred(tick: int):  # noqa: ANN202
        def make() -> TeacherAction:
            calls.append(tick)
            return TeacherAction(action=TEACHER, certified=False, patch_active=False, patch_start=None,
                                 age_ticks=0, level="default", e_star=np.zeros(10), tick=tick)
        return make

    c, ref = Coordinator(CoordinatorConfig(), TCFG), Feed()
    students = [STUDENT, STUDENT, None, None, np.array([np.nan] * 6), STUDENT, STUDENT]
    for k, st in enumerate(students):
        d = c.step(k, 0.02 * k, IN_L, None, st, None, deferred(k))
        r = ref(IN_L, student=st, certified=False)
        assert np.array_equal(d.applied, r.applied) and d.source == r.source and d.reason == r.reason
        if d.source == "student":
            assert d.teacher_action is None and d.teacher_level == ""
        else:
            assert np.array_equal(d.teacher_action, TEACHER) and d.teacher_level == "default"
    # student held one tick (2), then missing (3) and non-finite (4): the teacher acts there only
    assert calls == [3, 4]
