"""Teacher and coordinator nodes over DDS: a bad student's actions never reach the robot."""
from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped
from std_srvs.srv import SetBool

from ros_graph import nodes, probe
from rtl_common.ros_convert import accel_to_array, seconds_of
from rtl_interfaces.msg import CoordinatorStatus, TeacherPatch


def _graph(kind: str, log_dir: str = "") -> list[tuple[str, str, dict]]:
    return [("sim_bridge", "rtl_sim_bridge.bridge_node",
             {"mode": "lockstep", "world": "flat", "overrides": "{start_paused: true, camera_enabled: false}"}),
            ("sensing", "rtl_sensing.sensing_node", {}),
            ("teacher", "rtl_locomotion.teacher_node", {}),
            ("coordinator", "rtl_locomotion.coordinator_node", {"log_dir": log_dir}),
            ("student", "rtl_locomotion.scripted_student_node", {"kind": kind}),
            ("leg_controller", "rtl_locomotion.leg_controller_node",
             {"action_source": "topic", "wait_for_reference": False})]


@pytest.mark.parametrize("kind,reason", [("nan", "student_nonfinite"), ("outside", "student_outside_A")])
def test_bad_student_is_replaced_by_the_teacher(kind: str, reason: str, tmp_path) -> None:
    log_dir = tmp_path / "coordinator"
    with nodes(*_graph(kind, str(log_dir))) as procs, probe() as p:
        for topic, msg_type in (("/locomotion/status", CoordinatorStatus), ("/locomotion/action", AccelStamped),
                                ("/locomotion/teacher/patch", TeacherPatch)):
            p.listen(topic, msg_type)
        pause = p.create_client(SetBool, "/sim/pause")
        topics = ("/locomotion/action", "/locomotion/student/action", "/locomotion/teacher/patch", "/joint_commands")
        assert p.spin_until(lambda: pause.service_is_ready() and all(p.count_publishers(t) >= 1 for t in topics),
                            60.0, procs), "graph did not come up"
        pause.call_async(SetBool.Request(data=False))
        status = p.msgs["/locomotion/status"]
        assert p.spin_until(lambda: status and seconds_of(status[-1].header.stamp) >= 3.0, 120.0, procs)
        statuses = list(status)
        applied = {seconds_of(m.header.stamp): accel_to_array(m.accel) for m in p.msgs["/locomotion/action"]}
        teacher = {seconds_of(m.header.stamp): accel_to_array(m.action) for m in p.msgs["/locomotion/teacher/patch"]}
    assert len(statuses) > 100
    checked = [m for m in statuses if seconds_of(m.header.stamp) in applied]
    assert len(checked) >= len(statuses) - 2, "every decision is published as the applied action"
    for m in checked:
        t = seconds_of(m.header.stamp)
        a = applied[t]
        assert np.all(np.isfinite(a)) and np.all(np.abs(a[:3]) <= 10.0) and np.all(np.abs(a[3:]) <= 20.0)
        assert m.mode in ("teacher", "stand") or reason in m.reason, f"t={t}: {m.mode} {m.reason}"
        if t in teacher:
            np.testing.assert_allclose(a, np.clip(teacher[t], [-10] * 3 + [-20] * 3, [10] * 3 + [20] * 3))
    # every tick the student would have been in charge it was rejected, with the reason, and counted
    rejected = sum(1 for m in statuses if reason in m.reason)
    assert abs(statuses[-1].rejected_student_actions - rejected) <= 2, "each rejected action is counted"
    assert all(m.mode != "student" or reason in m.reason for m in statuses)
    # the coordinator's own arbitration log, finalised at shutdown, holds every decision
    from rclpy.serialization import deserialize_message

    from rtl_bringup.bag import info, iter_messages

    counts = info(log_dir)["topics"] if "topics" in info(log_dir) else None
    logged = [deserialize_message(d, CoordinatorStatus)
              for _, _, d, _ in iter_messages(log_dir, topics=["/locomotion/status"])]
    assert len(logged) >= len(statuses), f"arbitration log has {len(logged)} of {len(statuses)} decisions ({counts})"
    assert {m.reason for m in logged} >= {m.reason for m in statuses}
