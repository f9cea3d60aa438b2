"""`rtl teacher stress`: bad students against the teacher in the fast loop, and its verdict."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rtl_bringup.cli import main as rtl
from rtl_bringup.teacher_stress import StressOptions, stress_run


def test_nan_student_and_teacher_alone_stay_up_and_are_reported(tmp_path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "stress.json"
    rc = rtl(["teacher", "stress", "--students", "nan,none", "--seeds", "3", "--world", "flat",
              "--max-time", "3", "--jobs", "2", "--json", str(out)])
    text = capsys.readouterr().out
    assert rc == 0, text
    runs = json.loads(out.read_text())["runs"]
    assert [(r["student"], r["seed"]) for r in runs] == [("nan", 3), ("none", 3)]
    for r in runs:
        assert r["passed"] and not r["fell"] and r["sim_time_s"] == pytest.approx(3.0, abs=0.03)
        # every tick a NaN (or no) action came, so the teacher acted on every tick
        assert r["teacher_share"] == pytest.approx(1.0) and r["patches"] >= 1
        assert 0.0 < r["certified_share"] <= 1.0 and r["outside_S_late"] == 0
    assert "2 of 2 runs stayed up" in text and "nan" in text


def test_certificates_the_robot_leaves_are_counted() -> None:
    """``max_vx`` on the wild course leaves certified ellipsoids (the walking robot is not the model): the
    run counts each such patch, and those ticks lower the certified share; with ``void_on_exit: off``
    (the old report) nothing is counted."""
    opts = StressOptions(students=["max_vx"], seeds=[0], profile="wild", max_time_s=10.0)
    flagged = stress_run("max_vx", 0, opts)
    old = stress_run("max_vx", 0, StressOptions(students=["max_vx"], seeds=[0], profile="wild", max_time_s=10.0,
                                                teacher_overrides={"lmi": {"void_on_exit": "off"}}))
    assert old.voided == 0 and flagged.voided >= 1
    assert (flagged.patches, flagged.outside_S_late, flagged.fell) == (old.patches, old.outside_S_late, old.fell)
    assert flagged.certified_share < old.certified_share


def test_trace_has_every_tick(tmp_path) -> None:  # noqa: ANN001
    import csv

    from rtl_bringup.teacher_stress import TRACE_COLUMNS

    opts = StressOptions(students=["random"], seeds=[2], world="flat", max_time_s=1.0, trace_dir=str(tmp_path))
    r = stress_run("random", 2, opts)
    rows = list(csv.DictReader((tmp_path / "random-seed2.csv").open()))
    assert tuple(rows[0]) == TRACE_COLUMNS and len(rows) == round(r.sim_time_s / 0.02)
    sources = {row["source"] for row in rows}
    assert sources <= {"student", "teacher", "standstill"} and "teacher" in sources
    assert all(abs(float(row["a_wx"])) <= 20.0 and 0.1 < float(row["true_height"]) < 0.5 for row in rows)
    assert max(abs(float(row["e_roll"])) for row in rows) == pytest.approx(r.max_roll, abs=1e-3)
    # the walking layer's columns: feet as 0/1 strings, torques and moments in N m
    assert all(len(row[k]) == 4 and set(row[k]) <= {"0", "1"} for row in rows for k in ("loaded", "contacts"))
    hips = [float(row["swing_hip_torque"]) for row in rows]
    assert all(h == 0.0 for h, row in zip(hips, rows) if row["loaded"] == "1111")    # no leg swings
    assert max(abs(h) for h in hips) > 1.0
    for k in ("true_roll_rate", "qp_roll_moment", "foot_roll_moment"):
        assert all(np.isfinite(float(row[k])) for row in rows)
    assert all(float(row["qp_roll_moment"]) == 0.0 for row in rows if row["loaded"] == "0000")


def test_leaving_S_after_a_patch_start_fails_the_run() -> None:
    """A safety set far smaller than the robot's walking errors: e is outside S on ticks that are not a
    patch's first, which the criterion does not allow; the verdict says so."""
    opts = StressOptions(students=["nan"], seeds=[3], world="flat", max_time_s=1.0,
                         teacher_overrides={"sets": {"c": [0.002, 0.002]}})
    r = stress_run("nan", 3, opts)
    assert r.outside_S_late > 10 and not r.passed


@pytest.mark.parametrize("args, msg", [(["--students", "bogus"], "students must be"),
                                       (["--set", "sets.c"], "SECTION.KEY=VALUE"),
                                       (["--max-time", "-1"], "positive"), (["--jobs", "0"], "--jobs"),
                                       (["--walk-set", "gait"], "--walk-set wants SECTION.KEY=VALUE"),
                                       (["--walk-set", "gait.duty=2"], "locomotion.yaml with its overrides: gait.duty"),
                                       (["--set", "sets.bogus=1"], "teacher.yaml with its overrides: sets.bogus"),
                                       (["--world", "moon"], "moon: <world>: no world of that name"),
                                       (["--profile", "strict"], "strict: <profile>: no teacher profile"),
                                       (["--seeds", "0-x"], "--seeds wants integers or ranges"),
                                       (["--seeds", "5-3"], "runs backwards")])
def test_bad_usage_is_refused_with_a_reason(args, msg, capsys) -> None:  # noqa: ANN001
    assert rtl(["teacher", "stress", *args]) == 2
    assert msg in capsys.readouterr().err


def test_student_summaries_add_up_the_runs() -> None:
    from rtl_bringup.teacher_stress import StressResult, student_summaries

    def run(student: str, seed: int, fell: bool, late: int, roll: float) -> StressResult:
        return StressResult(student, seed, fell, 3.0 if fell else None, 60.0, "4/4", 0.9, 0.95, 10, late, roll,
                            0.2, 3.0, 10.0)

    rows = [run("max_vx", 0, False, 4, 0.30), run("random", 0, True, 10, 0.95), run("max_vx", 1, True, 7, 0.90),
            run("random", 1, False, 0, 0.15)]
    assert student_summaries(rows) == [
        "max_vx: 1 of 2 up; 11 ticks outside S after a patch's first; largest roll 0.60 rad on average, 0.90 at most",
        "random: 1 of 2 up; 10 ticks outside S after a patch's first; largest roll 0.55 rad on average, 0.95 at most"]


def test_first_actions_are_counted_with_their_age(capsys) -> None:  # noqa: ANN001
    """Every patch's first action is counted, with how old its gain was. Inline (untimed, deterministic)
    every trigger tick solves its own state to the end: on this run every first action is at age 0; the
    thread worker (the robot's) reports the same counts, measured."""
    from rtl_bringup.teacher_stress import first_action_summary, run

    for worker in ("inline", "thread"):
        opts = StressOptions(students=["max_vx"], seeds=[0], world="flat", max_time_s=4.0, profile="wild",
                             worker=worker)
        (r,) = run(opts)
        text = capsys.readouterr().out
        assert 0 < r.first_actions <= r.patches + 1, r       # each patch acts first once (one may still be solving)
        assert r.first_certified_age0 <= min(r.first_age0, r.first_certified) <= r.first_actions
        assert r.first_actions <= r.triggers and 0 < r.trigger_ready <= r.triggers, r
        assert first_action_summary([r], worker) in text and f"({worker} worker)" in text
        if worker == "inline":                                    # deterministic: this run, exactly
            assert r.first_actions == r.patches and r.first_age0 == r.first_actions, r


def test_first_action_summary_adds_up_the_runs() -> None:
    from rtl_bringup.teacher_stress import StressResult, first_action_summary

    def run(n: int, age0: int, cert: int, cert0: int) -> StressResult:
        return StressResult("random", 0, False, None, 60.0, "4/4", 0.9, 0.95, n, 0, 0.2, 0.2, 3.0, 10.0,
                            first_actions=n, first_age0=age0, first_certified=cert, first_certified_age0=cert0)

    assert first_action_summary([run(10, 9, 8, 8), run(30, 27, 20, 19)], "thread") == (
        "patch age at first action (thread worker): 0 ticks in 36 of 40 patches (90.0 %); certified 28 (70.0 %), "
        "of those 27 at age 0 (96.4 %)")
    assert first_action_summary([], "inline") == "no patch acted (inline worker)"
    ready = run(10, 9, 8, 8)
    ready.triggers, ready.trigger_ready = 10, 10
    later = run(30, 27, 20, 19)
    later.triggers, later.trigger_ready = 31, 29
    assert first_action_summary([ready, later], "thread").endswith(
        "(96.4 %). A verified gain solved for the trigger state was ready at the trigger tick in 39 of 41 triggers "
        "(95.1 %)")
    with pytest.raises(ValueError, match="worker must be one of inline, thread"):
        StressOptions(worker="process").validate()


def test_seeds_take_ranges() -> None:
    from rtl_bringup.teacher_stress import parse_seeds

    assert parse_seeds("0,3,5-7") == [0, 3, 5, 6, 7] and parse_seeds("0-79") == list(range(80))
