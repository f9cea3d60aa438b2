"""Fault injection, the student: killed, hung, NaN, outside A, wrong rate (real launches, wild, lockstep).

Each case: no fall, the coordinator's reason names the fault from the fault on, the teacher acts on
every tick the student's action is not usable, and the bag is complete and readable.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from fault_runs import ACCEL, FAULT_AT_S, add_relay, assert_common, base_profile, kill, launch, read_run

STUDENT_ACTION = [("/locomotion/student/action", ACCEL)]

CASES = {
    # name: (relay fault or None, expected reasons)
    "hung": ({"kind": "drop", "start_s": FAULT_AT_S}, ("student_missing", "student_stale")),
    "nan": ({"kind": "nan", "start_s": FAULT_AT_S}, ("student_nonfinite",)),
    "outside_A": ({"kind": "constant", "value": 50.0, "start_s": FAULT_AT_S}, ("student_outside_A",)),
    "wrong_rate": ({"kind": "every_n", "every_n": 3, "start_s": FAULT_AT_S}, ("student_missing", "student_stale")),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_student_is_replaced_by_the_teacher(tmp_path: Path, case: str) -> None:
    fault, want = CASES[case]
    prof = base_profile()
    add_relay(prof, "student", STUDENT_ACTION, fault)
    run = launch(tmp_path, prof)
    assert run.rc == 0, run.tail()
    rb = read_run(run.bag)
    assert_common(run, rb, FAULT_AT_S, want)
    if case != "wrong_rate":
        # from one tick after the fault on, the student never acts again: the teacher's action is applied
        assert rb.teacher_acts_after(FAULT_AT_S + 0.03), sorted(set(rb.reasons_after(FAULT_AT_S)))
    else:
        # one action in three: the action is reused for one tick (20 ms old, not stale yet), then the
        # teacher acts (student_stale): never more than two student ticks in a row
        after = rb.reasons_after(FAULT_AT_S + 0.1)
        runs, longest = 0, 0
        for r in after:
            runs = runs + 1 if r == "student" else 0
            longest = max(longest, runs)
        assert longest <= 2, f"{longest} student ticks in a row at one action in three"
        assert after.count("student_stale") >= 0.25 * len(after), sorted(set(after))


def test_student_killed(tmp_path: Path) -> None:
    prof = base_profile()
    run = launch(tmp_path, prof, act_at_s=FAULT_AT_S, act=kill("student"))
    assert run.rc == 0, run.tail()
    assert run.acted_at is not None and "student (optional) exited with code -9" in run.out, run.tail()
    rb = read_run(run.bag)
    assert_common(run, rb, run.acted_at, ("student_missing", "student_stale"))
    assert rb.teacher_acts_after(run.acted_at + 0.5), sorted(set(rb.reasons_after(run.acted_at)))
