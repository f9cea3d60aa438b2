"""On-time gains: the solve-ahead worker, gain age at first action, mid-patch adoption, and a nominal
closed loop of teacher + coordinator with bad students."""
from __future__ import annotations

import time

import numpy as np
import pytest

from rtl_locomotion.coordinator import Coordinator, CoordinatorConfig
from rtl_locomotion.teacher import SolveAheadWorker, Teacher, _Request
from rtl_locomotion.teacher_model import load_teacher_config

S_D = np.array([0.30, 0, 0, 0, 0.4, 0, 0, 0, 0, 0.0])


def ramp(n: int, h0: float = 0.08, dh: float = 0.004) -> list[np.ndarray]:
    """e_h rising steadily (vz consistent with it) through L's boundary (0.105)."""
    out = []
    for k in range(n):
        e = np.zeros(10)
        e[0] = h0 + dh * k
        e[6] = dh / 0.02
        e[1] = 0.05
        out.append(e)
    return out


def trigger_tick(seq: list[np.ndarray]) -> int:
    return next(k for k, e in enumerate(seq) if e[0] > 0.105)


@pytest.mark.parametrize("budget, level", [(0.008, "solve"), (0.0, "presolved")])
def test_gain_ready_at_the_trigger_tick(budget: float, level: str) -> None:
    """With a budget the trigger's own state is solved at once (age 0); without, the worker's patch
    (solved ahead on an earlier, predicted state) is checked against the real state and acts."""
    cfg = load_teacher_config("default", {"worker": {"mode": "inline"}, "solver": {"trigger_budget_s": budget}})
    seq = ramp(12)
    k_trig = trigger_tick(seq)
    with Teacher(cfg) as t:
        for k, e in enumerate(seq):
            a = t.step(e, S_D + e, k)
            if k == k_trig:
                assert a.patch_active and a.first_action and a.patch_start == k
                assert a.certified and a.level == level
                age = a.age_ticks
                assert (age == 0) if level == "solve" else (1 <= age <= k_trig)
        assert t.first_action_ages == [age]
        # inside the patch the age grows by one per tick
        assert a.age_ticks == age + (len(seq) - 1 - k_trig)


def test_thread_worker_keeps_a_patch_at_hand() -> None:
    cfg = load_teacher_config("default", {"worker": {"mode": "thread"}, "solver": {"trigger_budget_s": 0.0}})
    seq = ramp(12)
    k_trig = trigger_tick(seq)
    with Teacher(cfg) as t:
        for k, e in enumerate(seq):
            if k == k_trig:
                deadline = time.monotonic() + 5.0
                while not t.worker.idle and time.monotonic() < deadline:
                    time.sleep(0.002)
            a = t.step(e, S_D + e, k)
            if k == k_trig:
                assert a.certified and a.level == "presolved" and a.age_ticks >= 1
        assert t.counters["worker_requests"] >= 1 and t.counters["worker_solved"] >= 1
    assert not t.worker._thread.is_alive()                           # noqa: SLF001 - close() stopped it


def test_process_worker_round_trip() -> None:
    cfg = load_teacher_config("default")
    w = SolveAheadWorker(cfg, "process")
    try:
        e = np.zeros(10)
        e[0] = 0.12
        w.submit(_Request("ahead", 3, S_D + e, e, cfg.patch.chi * e, cfg.patch.tau, time_limit_s=1.0))
        deadline = time.monotonic() + 60.0
        got = []
        while not got and time.monotonic() < deadline:
            got = w.poll()
            time.sleep(0.01)
        assert got, "no result from the worker process"
        req, out = got[0]
        assert req.tick == 3 and out.result.status == "solved" and out.check.certified
        assert w.idle
    finally:
        w.close()


def test_uncertified_patch_adopts_a_background_solve() -> None:
    """No time at the trigger and nothing at hand: the teacher acts uncertified, then adopts the
    worker's exact solve as soon as it certifies the current state."""
    cfg = load_teacher_config("default", {"worker": {"mode": "inline", "predict": False},
                                          "solver": {"trigger_budget_s": 0.0}})
    with Teacher(cfg) as t:
        t.default_gain = None
        e0 = np.zeros(10)
        e0[0] = 0.05
        t.step(e0, S_D + e0, 0, feed=False)
        e = np.zeros(10)
        e[0], e[4] = 0.13, 0.3
        a = t.step(e, S_D + e, 1)
        assert a.patch_active and not a.certified and a.level == "standstill"
        a = t.step(e, S_D + e, 2)
        assert a.certified and a.level == "adopted" and t.counters["adopted"] == 1
        assert t.counters["uncertified_ticks"] == 1 and t.counters["certified_ticks"] == 1


@pytest.mark.parametrize("student_kind, seed", [("random_in_A", 1), ("random_in_A", 2), ("push_vx", 0)])
def test_nominal_closed_loop_with_bad_students(student_kind: str, seed: int) -> None:
    """Teacher + coordinator on the (time-varying) nominal model with a bad student for 12 s of ticks.

    Always in sync; no exception; whenever e is outside S after a trigger tick, the acting patch is
    flagged uncertified (the guarantee is never claimed where it fails); a certified window keeps e in
    S throughout; with the vx-pushing student e is back inside S right after every trigger."""
    # no wall-clock budget or time limit: the test does not depend on the machine's load (with a generous
    # trigger budget alone, the 0.1 s limit of the inline worker's solves still ran out on a loaded machine)
    cfg = load_teacher_config("default", {"worker": {"mode": "inline"}, "solver": {"wall_clock_budgets": False}})
    model = cfg.teacher_model()
    rng = np.random.default_rng(seed)
    co = Coordinator(CoordinatorConfig(), cfg)
    e = np.zeros(10)
    outside_after = 0
    with Teacher(cfg) as t:
        for k in range(600):
            s = S_D + e
            ta = t.step(e, s, k)
            if student_kind == "random_in_A":
                student = rng.uniform(-1, 1, 6) * np.array([10, 10, 10, 20, 20, 20])
            else:
                student = np.array([10.0, 0, 0, 0, 0, 0])
            d = co.step(k, 0.02 * k, e, s, student, None, ta)
            assert d.teacher_in_sync
            if d.region == "outside_S" and not d.new_patch:
                outside_after += 1
                assert d.mode == "teacher" and not d.certified, f"tick {k}: outside S under a certified patch"
            e = model.A(s) @ e + model.B(s) @ d.applied
            e[3] = 0.0
        c = co.counters
        assert c["patches"] >= 3 and c["teacher_ticks"] == c["certified_ticks"] + c["uncertified_ticks"]
        assert c["certified_ticks"] >= 0.8 * c["teacher_ticks"]
        if student_kind == "push_vx":
            assert outside_after == 0, "e left S beyond the first tick after a trigger"
        assert t.counters.get("exception", 0) == 0
        # on the model the certificate is about, no certified state ever leaves its ellipsoid or S
        assert not any(k.startswith("void_") for k in t.counters), dict(t.counters)
        st = t.status()
        # a certified first action is on time: solved for the trigger tick itself
        certified_first = [(age, lvl) for age, cert, lvl in t.first_actions if cert]
        assert all(age == 0 and lvl == "solve" for age, lvl in certified_first), certified_first
        assert st["certified_first_fraction"] >= (0.95 if student_kind == "push_vx" else 0.5)


def _pushed_loop(void_on_exit: str, ticks: int = 300) -> tuple[list[tuple[bool, bool, bool, str, np.ndarray]], dict]:
    """The nominal loop of the test above with the vx-pushing student, plus a forward push of 4 m/s^2 on
    every teacher tick that the model does not know (the walking robot realises about half of a braking
    command). Per teacher tick: (flagged certified, e outside S, the certificate's first tick, level, applied)."""
    cfg = load_teacher_config("default", {"worker": {"mode": "inline"}, "solver": {"wall_clock_budgets": False},
                                          "lmi": {"void_on_exit": void_on_exit}})
    model, sets = cfg.teacher_model(), cfg.teacher_sets()
    co = Coordinator(CoordinatorConfig(), cfg)
    push = np.zeros(10)
    push[4] = 0.02 * 4.0
    e = np.zeros(10)
    out = []
    with Teacher(cfg) as t:
        for k in range(ticks):
            s = S_D + e
            ta = t.step(e, s, k)
            d = co.step(k, 0.02 * k, e, s, np.array([10.0, 0, 0, 0, 0, 0]), None, ta)
            if d.mode == "teacher":
                # a certificate starts at a trigger, or where an adopted gain certifies an uncertified patch
                starts = bool(d.new_patch) or not (out and out[-1][0])
                out.append((bool(d.certified), not sets.in_S(e), starts, ta.level, d.applied.copy()))
            e = model.A(s) @ e + model.B(s) @ d.applied + (push if d.mode == "teacher" else 0.0)
        return out, dict(t.counters)


def test_a_certified_patch_whose_state_leaves_s_is_flagged_uncertified() -> None:
    """The certificate is a statement about the model: once the robot does not follow it and the state
    leaves S after the patch's first tick (or the gain's ellipsoid), the rest of the window is flagged
    uncertified (``flag``), the same gain acting; ``resolve`` also re-solves for the state; ``off`` is the
    old claim, kept as a switch, and shows what the flag prevents."""
    off, c_off = _pushed_loop("off")
    assert any(cert and outside and not first for cert, outside, first, _, _ in off)     # the false claim
    flag, c_flag = _pushed_loop("flag")
    assert not any(cert and outside and not first for cert, outside, first, _, _ in flag)
    assert c_flag.get("void_left_S", 0) + c_flag.get("void_left_ellipsoid", 0) >= 1
    assert any(lvl.startswith("void:") and not cert for cert, _, _, lvl, _ in flag)
    assert sum(cert for cert, *_ in flag) < sum(cert for cert, *_ in off)
    assert len(flag) == len(off) and all(np.array_equal(a[4], b[4]) for a, b in zip(flag, off))   # same actions
    resolve, c_res = _pushed_loop("resolve")
    assert not any(cert and outside and not first for cert, outside, first, _, _ in resolve)
    levels = [lvl for *_, lvl, _ in resolve]
    first_void = next(i for i, lvl in enumerate(levels) if lvl.startswith("void:"))
    assert "adopted" in levels[first_void:] and c_res.get("adopted", 0) >= 1   # a gain for the state took over
