"""Issue 5's bad students over DDS: random actions in A, and a student at A's forward limit (`max_vx`), each
for 60 s on the wild course, the teacher on.

The real launch of the shipped `bad_student` profile (`rtl demo --profile bad_student`: the runtime graph
with a scripted student in place of the HP-Student, the teacher and the coordinator on the `wild` profile:
attitude rows, rate guards, decoupled gains, probation, student authority; lockstep, the launcher's
repeatable start), on the wild world without its push schedule. Each run is also checked against the fast loop's run of
the same case (`rtl teacher stress`): every applied action and every reason must be the same, to the bit,
so the stress sweep's 160 runs say what the graph does. With the default profile the random student
brings the robot down at 23.4 s here, and in the fast loop `max_vx` falls within 16 s on seeds 0 and 1
(`docs/teacher.md`, eighth and ninth integrations).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import yaml

from fault_runs import PROFILES, assert_common, launch, node, read_run, world_with_pushes

SECONDS = 60.0
STUDENT_REASONS = ("student", "student_limited")


def _fast_loop_decisions(kind: str) -> dict[int, tuple[np.ndarray, str]]:
    """The same case in one process: the loop of `rtl teacher stress --profile wild` (inline, no pushes)."""
    from rtl_bringup.teacher_stress import StressOptions, stress_loop

    loop = stress_loop(kind, 0, StressOptions(profile="wild", world="wild", max_time_s=SECONDS, pushes=False))
    try:
        res = loop.run_episode(keep_records=True)
    finally:
        loop.close()
    return {r.tick: (np.asarray(r.decision.applied, float), r.decision.reason) for r in res.records}


# Seed 0. Before the repeatable start (session 17) max_vx was out of the suite: arming came on a tick set by
# the health check's wall-clock timing, and it fell in 2 of 6 runs on an idle machine (at 14.8 s in one).
# `rtl teacher stress` measures both students over 160 runs; issue 5 is open on the falls it finds.
@pytest.mark.parametrize("kind", ["random", "max_vx"])
def test_bad_student_does_not_bring_the_robot_down(tmp_path: Path, kind: str) -> None:
    prof = yaml.safe_load((PROFILES / "bad_student.yaml").read_text())
    prof["world"] = world_with_pushes(tmp_path, [])      # the student is the only disturbance
    prof["duration_s"] = SECONDS
    prof["stop_when_done"] = False
    assert node(prof, "student")["module"] == "rtl_locomotion.scripted_student_node"
    node(prof, "student")["params"] = {"kind": kind, "seed": 0}
    assert node(prof, "teacher")["params"]["config"] == node(prof, "coordinator")["params"]["teacher_config"] == "wild"
    # the inline worker without solving ahead or wall-clock budgets: the teacher decides the same whatever
    # the load, and as the fast loop's teacher does (`rtl teacher stress`)
    node(prof, "teacher")["params"]["overrides"] = ("{worker: {mode: inline, ahead: false}, "
                                                    "solver: {wall_clock_budgets: false}}")
    # no wait may run out on a loaded machine (every input here comes, only late): each node waits for its
    # tick's inputs far longer than lockstep's defaults (measured: under a training run beside it, the leg
    # controller's 0.4 s state wait ran out at tick 0), and the bridge, last in the chain, longest
    for name, waits in (("sensing", {"imu_wait_s": 5.0, "reference_wait_s": 5.0}),
                        ("navigation", {"cloud_wait_s": 5.0}),
                        ("coordinator", {"student_wait_s": 5.0}),
                        ("leg_controller", {"state_wait_s": 10.0, "action_wait_s": 10.0})):
        node(prof, name).setdefault("params", {}).update(waits)
    node(prof, "sim_bridge").setdefault("params", {})["overrides"] = "{pushes: false, lockstep_timeout_s: 30}"
    run = launch(tmp_path, prof, timeout_s=900.0)
    assert run.rc == 0, run.tail()
    rb = read_run(run.bag)
    assert_common(run, rb, 0.0, ("trigger",))            # no fall, no gap, every action finite and in A
    # e leaves S at most on a patch's first tick (issue 5: "for no more than the first tick after a trigger")
    late = rb.outside_s_late("wild")
    assert not late, f"e outside S after a patch's first tick on {len(late)} ticks, from {late[0]:.2f} s"
    armed = rb.status_t >= rb.armed_at
    reasons = [r for r, a in zip(rb.reasons, armed) if a]
    student_ticks = sum(r in STUDENT_REASONS for r in reasons)
    # the student did act (and so did its actions reach the robot), the teacher took over again and
    # again, kept it on probation, and held its quick re-triggers to a reduced authority
    assert student_ticks >= 20, student_ticks
    assert sum("trigger" in r for r in reasons) >= 10
    assert sum(r == "probation" for r in reasons) >= 5
    assert sum(r.endswith("student_limited") for r in reasons) >= 5
    on_student = np.array([r in STUDENT_REASONS for r in rb.reasons]) & armed
    assert np.abs(rb.applied[on_student]).max() > 5.0     # large actions did get through at full authority
    # the graph is the fast loop: the same action and reason on every tick, to the bit
    fast = _fast_loop_decisions(kind)
    ticks = np.round(rb.status_t / 0.02).astype(int)
    common = [(i, k) for i, k in enumerate(ticks) if k in fast]
    assert len(common) >= 0.99 * SECONDS / 0.02, len(common)
    differ = [k for i, k in common if not (np.array_equal(rb.applied[i], fast[k][0]) and rb.reasons[i] == fast[k][1])]
    assert not differ, (f"the graph and the fast loop differ from tick {differ[0]} on ({len(differ)} ticks): "
                        f"{rb.reasons[ticks.tolist().index(differ[0])]} against {fast[differ[0]][1]}; "
                        f"waits that ran out: {run.expired_waits() or 'none'}")
