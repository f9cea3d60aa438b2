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
             # every node in lockstep, as `rtl launch` runs a lockstep profile: none goes on without a tick's
             # input (a realtime leg controller did, and a first tick whose patch came late went undecided)
             ("sensing", "rtl_sensing.sensing_node", {"mode": "lockstep"}),
             ("teacher", "rtl_locomotion.teacher_node", {}),
             # (the coordinator's realtime 0.05 s student wait found 4 answers late once on a slow stretch of
             # the machine, session 18)
             ("coordinator", "rtl_locomotion.coordinator_node", {"mode": "lockstep"}),
             ("student", "rtl_locomotion.student_node", {"checkpoint": str(ckpt)}),
             ("leg_controller", "rtl_locomotion.leg_controller_node",
              {"action_source": "topic", "wait_for_reference": False, "mode": "lockstep"})]
    with nodes(*graph) as procs, probe() as p:
        p.listen("/locomotion/status", CoordinatorStatus)
        p.listen("/locomotion/student/action", AccelStamped)
        p.listen("/state/error", TrackingError)
        pause = p.create_client(SetBool, "/sim/pause")

        # unpause only when every node (and the probe) has matched every publisher of its inputs: a
        # publisher being known in the graph is not enough (seen: the student's first action reached the
        # coordinator 0.8-1.5 s of sim time late in 5 of 12 runs)
        assert p.spin_until(lambda: pause.service_is_ready() and p.count_publishers("/locomotion/student/action") >= 1
                            and p.count_publishers("/joint_commands") >= 1, 60.0, procs), "graph did not come up"
        unmatched = p.unmatched(len(graph), 60.0)
        assert not unmatched, unmatched
        pause.call_async(SetBool.Request(data=False))
        status = p.msgs["/locomotion/status"]
        assert p.spin_until(lambda: status and seconds_of(status[-1].header.stamp) >= 6.0, 120.0, procs)
        errors = {seconds_of(m.header.stamp): np.asarray(m.s) for m in p.msgs["/state/error"]}
        actions = {seconds_of(m.header.stamp): accel_to_array(m.accel) for m in p.msgs["/locomotion/student/action"]}
        statuses = list(status)
    ticks = [t for t in errors if 0.5 <= t <= 6.0]
    assert len(ticks) > 250
    # Every error is answered, stamped with its tick, from the first tick on: the graph was matched
    # before the sim ran. The probe may still lose a sample on a loaded machine (at most 2); the hard
    # check is the coordinator's: it never found the student's action missing, late, held or outside A
    # (a student that skips one tick fails here: student_held).
    assert actions and min(actions) == 0.0, f"the probe's first student action is at {min(actions, default=None)} s"
    unseen = [t for t in ticks if t not in actions]
    assert len(unseen) <= 2, f"{len(unseen)} ticks without a student action at the probe: {unseen[:10]}"
    a = np.array([actions[t] for t in ticks if t in actions])
    assert np.all(np.abs(a[:, :3]) <= 10.0) and np.all(np.abs(a[:, 3:]) <= 20.0)
    decisions = [m for m in statuses if seconds_of(m.header.stamp) <= 6.0]
    assert seconds_of(decisions[0].header.stamp) == 0.0, "the probe missed the coordinator's first decision"
    reasons = Counter(m.reason for m in decisions)
    # The coordinator never had to replace this student's action (late, missing, out of A) ...
    assert not set(reasons) & {*BAD_STUDENT_REASONS, "student_held"}, reasons   # held: one tick missing
    assert decisions[-1].rejected_student_actions == decisions[0].rejected_student_actions
    # ... so outside teacher windows it is the student that acts. The start (the stand pose
    # dropping to the trot, one foot in contact) is a transient the teacher may catch: a window
    # of tau = 43 ticks, perhaps a re-patch, is allowed; most of the 5 s the student is in charge.
    windows = {R_WINDOW, R_REPATCH, R_HANDBACK, R_EARLY, *TRIGGER_REASONS}
    assert all(m.mode == "student" for m in decisions if m.reason not in windows), reasons
    assert np.mean([m.mode == "student" for m in decisions]) > 0.5, reasons
    heights = np.array([errors[t][0] for t in ticks])
    assert heights.min() > 0.2, "no fall"
