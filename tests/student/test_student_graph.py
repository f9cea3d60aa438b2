"""The HP-Student node over DDS: one action per tick, stamped like the error, from its checkpoint."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
from geometry_msgs.msg import AccelStamped
from std_srvs.srv import SetBool

from ros_graph import nodes, probe
from rtl_bringup.runtime_learning import LearningStudent
from rtl_common.ros_convert import accel_to_array, seconds_of
from rtl_interfaces.msg import CoordinatorStatus, TrackingError
from rtl_locomotion.coordinator import (BAD_STUDENT_REASONS, R_EARLY, R_HANDBACK, R_REPATCH, R_WINDOW,
                                        TRIGGER_REASONS)
from rtl_locomotion.student.config import load_student_config


def test_student_node_acts_every_tick_and_keeps_the_robot_walking(tmp_path: Path) -> None:
    st = LearningStudent(load_student_config(overrides={"learner": {"mode": "inline"}}))
    st.fit_physics_prior(4000, epochs=20)
    ckpt = st.save(tmp_path / "student.pt")
    graph = [("sim_bridge", "rtl_sim_bridge.bridge_node",
              {"mode": "lockstep", "world": "flat", "overrides": "{start_paused: true, camera_enabled: false}"}),
             ("sensing", "rtl_sensing.sensing_node", {}),
             ("teacher", "rtl_locomotion.teacher_node", {}),
             # lockstep, as the bridge: its realtime 0.05 s found 4 answers late once on a slow stretch of the
             # machine (session 18)
             ("coordinator", "rtl_locomotion.coordinator_node", {"mode": "lockstep"}),
             ("student", "rtl_locomotion.student_node", {"checkpoint": str(ckpt)}),
             ("leg_controller", "rtl_locomotion.leg_controller_node",
              {"action_source": "topic", "wait_for_reference": False})]
    with nodes(*graph) as procs, probe() as p:
        p.listen("/locomotion/status", CoordinatorStatus)
        p.listen("/locomotion/student/action", AccelStamped)
        p.listen("/state/error", TrackingError)
        pause = p.create_client(SetBool, "/sim/pause")

        def listening(topic: str, node: str) -> bool:
            return any(i.node_name == node for i in p.get_subscriptions_info_by_topic(topic))

        # unpause only when the student hears the errors and the coordinator hears the student: a
        # publisher being known is not enough (seen: the student's first action 0.6-2.0 s late)
        assert p.spin_until(lambda: pause.service_is_ready() and p.count_publishers("/locomotion/student/action") >= 1
                            and p.count_publishers("/joint_commands") >= 1 and listening("/state/error", "student")
                            and listening("/locomotion/student/action", "coordinator"), 60.0, procs), \
            "graph did not come up"
        pause.call_async(SetBool.Request(data=False))
        status = p.msgs["/locomotion/status"]
        assert p.spin_until(lambda: status and seconds_of(status[-1].header.stamp) >= 6.0, 120.0, procs)
        errors = {seconds_of(m.header.stamp): np.asarray(m.s) for m in p.msgs["/state/error"]}
        actions = {seconds_of(m.header.stamp): accel_to_array(m.accel) for m in p.msgs["/locomotion/student/action"]}
        statuses = list(status)
    ticks = [t for t in errors if 0.5 <= t <= 6.0]
    assert len(ticks) > 250
    # Every error is answered, stamped with its tick, once DDS has matched the student with the sensing
    # node and with the coordinator. The probe seeing all the endpoints does not mean those pairs have
    # matched: on a loaded machine the student's first action reached the probe at up to 1.26 s and the
    # coordinator at up to 1.52 s (session 20, 5 of 12 runs late), and until then the coordinator decided
    # without it (student_missing or _stale: the teacher acts, as it must). So the probe counts
    # from its first student action and the coordinator from its first student decision; both must come
    # within 2.5 s, and from then on the coordinator never found one missing, late, held or outside A
    # (a student that skips one tick fails here: student_held).
    assert actions and min(actions) <= 2.5, f"no student action at the probe by 2.5 s (first: {min(actions, default=None)})"
    unseen = [t for t in ticks if t >= min(actions) and t not in actions]
    assert len(unseen) <= 2, f"{len(unseen)} ticks without a student action at the probe: {unseen[:10]}"
    a = np.array([actions[t] for t in ticks if t in actions])
    assert np.all(np.abs(a[:, :3]) <= 10.0) and np.all(np.abs(a[:, 3:]) <= 20.0)
    up = min((seconds_of(m.header.stamp) for m in statuses if m.reason == "student"), default=None)
    assert up is not None and up <= 2.5, f"the coordinator decided on no student action by 2.5 s (first: {up})"
    late = [m for m in statuses if up <= seconds_of(m.header.stamp) <= 6.0]
    reasons = Counter(m.reason for m in late)
    # The coordinator never had to replace this student's action (late, missing, out of A) ...
    assert not set(reasons) & {*BAD_STUDENT_REASONS, "student_held"}, reasons   # held: one tick missing
    assert late[-1].rejected_student_actions == late[0].rejected_student_actions
    # ... so outside teacher windows it is the student that acts. The start (the stand pose
    # dropping to the trot, one foot in contact) is a transient the teacher may catch: a window
    # of tau = 43 ticks, perhaps a re-patch, is allowed; most of the 5 s the student is in charge.
    windows = {R_WINDOW, R_REPATCH, R_HANDBACK, R_EARLY, *TRIGGER_REASONS}
    assert all(m.mode == "student" for m in late if m.reason not in windows), reasons
    assert np.mean([m.mode == "student" for m in late]) > 0.5, reasons
    heights = np.array([errors[t][0] for t in ticks])
    assert heights.min() > 0.2, "no fall"
