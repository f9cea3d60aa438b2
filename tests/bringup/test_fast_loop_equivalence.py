"""The fast loop and the ROS graph make the same decisions (issue #6 item 3).

Same world and seed, the shipped student frozen (no learning, no exploration), the teacher
deterministic (inline, no solving ahead, no wall-clock budgets), lockstep: the applied action of every
tick over 10 s of sim time must be the same, to the bit, in the one-process loop and in the nodes over DDS.
(`tests/faults/test_bad_student_graph.py` checks the same over 60 s of the wild course, through the
launcher's repeatable start.)
"""
from __future__ import annotations

import numpy as np
from std_srvs.srv import SetBool

from ros_graph import nodes, probe
from rtl_bringup.fast_loop import FastLoop, LoopOptions
from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT, LearningStudent
from rtl_common.ros_convert import accel_to_array, seconds_of
from rtl_interfaces.msg import CoordinatorStatus
from rtl_locomotion.student.config import load_student_config

SECONDS = 10.0
# The two are equal to the bit: every component reads the very numbers its node reads off the wire (stamps
# through `wire_time`, the leg controller's velocity through the body-frame twist of /state/odom with
# `wire_velocity`). Before that round trip was reproduced (session 17) the actions differed by 3.6e-15 at
# tick 1, and the start-up's teacher window amplified that to 1.5e-2 by tick 100: the walk is chaotic, so
# any tolerance would hide a real difference sooner or later. A wiring or timing difference gives O(1).
DETERMINISTIC_TEACHER = "{worker: {mode: inline, ahead: false}, solver: {wall_clock_budgets: false}}"
# The `wild` teacher profile (attitude rows): on flat ground the default profile's h and vx rows leave the
# shipped student alone for these 10 s (since session 19 the start no longer triggers a patch), and the
# test must see the teacher act, hand back and the coordinator decide. `wild` patches once here.
PROFILE = "wild"


def _fast_loop_run() -> dict[int, tuple[np.ndarray, str]]:
    student = LearningStudent(load_student_config(overrides={"learner": {"mode": "inline"}}), learn=False)
    student.load(DEFAULT_CHECKPOINT)
    loop = FastLoop(LoopOptions(world="flat", seed=0, navigation=False, max_time_s=SECONDS, teacher_profile=PROFILE),
                    student)
    try:
        res = loop.run_episode(seed=0)
    finally:
        loop.close()
    return {r.tick: (np.asarray(r.decision.applied, float), r.decision.reason) for r in res.records}


def _graph_run() -> dict[int, tuple[np.ndarray, str]]:
    graph = [("sim_bridge", "rtl_sim_bridge.bridge_node",
              {"mode": "lockstep", "world": "flat", "seed": 0,
               "overrides": "{start_paused: true, camera_enabled: false, lockstep_timeout_s: 30}"}),
             ("sensing", "rtl_sensing.sensing_node", {"mode": "lockstep"}),
             ("teacher", "rtl_locomotion.teacher_node", {"config": PROFILE, "overrides": DETERMINISTIC_TEACHER}),
             ("coordinator", "rtl_locomotion.coordinator_node", {"mode": "lockstep", "teacher_config": PROFILE}),
             ("student", "rtl_locomotion.student_node", {"checkpoint": str(DEFAULT_CHECKPOINT), "learn": False}),
             ("leg_controller", "rtl_locomotion.leg_controller_node",
              {"action_source": "topic", "wait_for_reference": False, "mode": "lockstep"})]
    with nodes(*graph) as procs, probe() as p:
        p.listen("/locomotion/status", CoordinatorStatus)
        pause = p.create_client(SetBool, "/sim/pause")
        assert p.spin_until(lambda: pause.service_is_ready() and p.count_publishers("/locomotion/student/action") >= 1
                            and p.count_publishers("/locomotion/action") >= 1
                            and p.count_publishers("/joint_commands") >= 1
                            and p.count_publishers("/locomotion/status") >= 1, 60.0, procs), "graph did not come up"
        unmatched = p.unmatched(len(graph))   # every reader (the probe's too) matched: tick 0 counts
        assert not unmatched, unmatched
        pause.call_async(SetBool.Request(data=False))
        status = p.msgs["/locomotion/status"]
        assert p.spin_until(lambda: status and seconds_of(status[-1].header.stamp) >= SECONDS - 0.02, 240.0, procs)
        return {int(m.tick): (accel_to_array(m.applied_action), m.reason) for m in status}


def test_fast_loop_and_ros_graph_apply_the_same_actions_for_10_s() -> None:
    fast = _fast_loop_run()
    ros = _graph_run()
    assert len(fast) == int(round(SECONDS / 0.02))
    ticks = sorted(fast)
    missing = [k for k in ticks if k not in ros]
    assert not missing, f"the graph decided no action at ticks {missing[:10]}"
    a_fast = np.array([fast[k][0] for k in ticks])
    a_ros = np.array([ros[k][0] for k in ticks])
    diff = np.abs(a_fast - a_ros).max(axis=1)
    bad = diff > 0.0
    first = int(np.argmax(bad)) if np.any(bad) else None
    assert first is None, (f"first difference at tick {ticks[first]}: fast {a_fast[first]} ({fast[ticks[first]][1]}) "
                           f"vs graph {a_ros[first]} ({ros[ticks[first]][1]}); max {diff.max():.3g}")
    assert [fast[k][1] for k in ticks] == [ros[k][1] for k in ticks], "the same decision (reason) every tick"
    assert len({fast[k][1] for k in ticks}) > 2, "the run exercised the teacher, not only the student"
