"""The one-process fast loop: wiring, determinism, the teacher replacing bad students, guard rows."""
from __future__ import annotations

import numpy as np
import pytest

from rtl_bringup.fast_loop import FastLoop, LoopOptions
from rtl_locomotion.scripted_student import ScriptedStudent
from rtl_locomotion.teacher_model import load_teacher_config


class Scripted:
    def __init__(self, kind: str, seed: int = 1) -> None:
        self.script = ScriptedStudent(kind, seed=seed)

    def act(self, tick: int, t: float, obs: np.ndarray) -> np.ndarray | None:
        return self.script.action(t)


def _run(kind: str | None, seconds: float, **opts) -> tuple[FastLoop, object]:
    loop = FastLoop(LoopOptions(world="flat", navigation=False, **opts), Scripted(kind) if kind else None)
    try:
        return loop, loop.run_episode(max_time_s=seconds)
    finally:
        loop.close()


def test_bad_option_is_rejected() -> None:
    with pytest.raises(ValueError, match="state_source"):
        FastLoop(LoopOptions(state_source="oracle"))


def test_walking_layer_overrides_reach_the_leg_controller() -> None:
    loop = FastLoop(LoopOptions(world="flat", navigation=False, locomotion_overrides={"swing": {"kp": 25.0}}))
    try:
        assert loop.ctrl.cfg.swing.kp == 25.0 and loop.ctrl.cfg is loop.loc_cfg
    finally:
        loop.close()
    with pytest.raises(ValueError, match="swing.kp"):
        FastLoop(LoopOptions(world="flat", navigation=False, locomotion_overrides={"swing": {"kp": -1.0}}))


def test_teacher_alone_walks_and_the_same_seed_repeats() -> None:
    _, a = _run(None, 3.0)
    loop = FastLoop(LoopOptions(world="flat", navigation=False, seed=5))
    try:
        loop.run_episode(max_time_s=4.0)                    # another episode first: nothing may carry over
        b = loop.run_episode(seed=0, max_time_s=3.0)
    finally:
        loop.close()
    assert not a.fell and a.ticks == 150
    assert a.teacher_share == 1.0                      # no student: every tick is the teacher's
    # a start-up trigger at tick 1 is allowed (the estimator no longer reads a false velocity there: tests/sensing)
    assert {r.reason for r in a.records} - {"student_missing", "teacher_window", "trigger_margin_no_prev",
                                            "trigger_outside_S", "handback+student_missing", "repatch"} == set()
    np.testing.assert_array_equal(np.array([r.applied for r in a.records]), np.array([r.applied for r in b.records]))
    assert a.energy_j > 0 and 100 < a.avg_power_w < 2000


@pytest.mark.parametrize("kind,reason", [("nan", "student_nonfinite"), ("outside", "student_outside_A")])
def test_bad_student_actions_never_reach_the_robot(kind: str, reason: str) -> None:
    _, res = _run(kind, 1.0)
    applied = np.array([r.applied for r in res.records])
    assert np.all(np.isfinite(applied)) and np.all(np.abs(applied[:, :3]) <= 10.0 + 1e-9)
    assert sum(r.reason == reason for r in res.records) > 0
    assert all(r.source != "student" for r in res.records)


def test_without_teacher_the_student_acts_alone() -> None:
    _, res = _run("zero", 0.5, teacher=False)
    assert all(r.source == "student" for r in res.records)
    assert np.allclose(np.array([r.applied for r in res.records]), 0.0)


def test_guard_rows_trigger_a_patch_but_are_not_safety_rows() -> None:
    sets = load_teacher_config("wild").teacher_sets()
    e = np.zeros(10)
    assert sets.region(e) == "L"
    e[7] = 1.2 * sets.g[0]                               # wx beyond its guard, every safety row at 0
    assert sets.region(e) == "S\\L" and sets.in_S(e) and not sets.in_L(e)
    assert sets.in_A(np.array([0, 0, 0, 19.0, 0, 0]))    # A is the paper's
    assert np.all(np.abs(sets.clip_action(np.full(6, 50.0))) <= sets.d)
    # teacher_d: the teacher's own, smaller box; A (what the coordinator accepts) stays the paper's
    small = load_teacher_config("wild", {"sets": {"teacher_d": [10.0] * 6}}).teacher_sets()
    assert small.in_A(np.array([0, 0, 0, 19.0, 0, 0]))
    assert np.array_equal(np.abs(small.clip_action(np.full(6, 50.0))), np.full(6, 10.0))


def test_a_dead_teacher_leaves_the_stand_still_to_the_coordinator() -> None:
    """The teacher's candidate stops at 10 s (its node dead or hung) under a random student on the wild
    course: every tick the teacher is needed, the coordinator applies the stand-still itself. Zero
    acceleration instead (the rule before) brought the robot down within 2.4 s on 8 of 8 seeds."""
    loop = FastLoop(LoopOptions(world="wild", seed=0, max_time_s=15.5, teacher_profile="wild", stop_when_done=False,
                                sim_overrides={"pushes": False}), Scripted("random", seed=0))
    step = loop.teacher.step
    loop.teacher.step = lambda e, s, k, **kw: None if 10.0 <= 0.02 * k < 15.0 else step(e, s, k, **kw)
    try:
        res = loop.run_episode()
    finally:
        loop.close()
    dead = [r for r in res.records if 10.0 <= r.t < 15.0]
    still = [r for r in dead if r.source == "standstill"]
    assert not res.fell and res.sim_time == pytest.approx(15.5, abs=0.03)
    assert len(still) > 200 and all("teacher_missing" in r.reason for r in still)
    assert all(r.source in ("standstill", "student") for r in dead)
    applied = np.array([r.decision.applied for r in still])
    assert np.all(np.isfinite(applied)) and np.abs(applied).max() > 1.0     # it acts: not zero
