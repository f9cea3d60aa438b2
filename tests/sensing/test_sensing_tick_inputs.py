"""The sensing node over DDS, fed by hand: what a tick's error and cloud use does not depend on the order
the topics arrive in (the races a loaded machine loses; CI lost the first at tick 1 in session 17).

- the error at tick k uses the reference stamped at tick k-1, even when tick k's joint states come first;
- a reference that stops coming is waited for once (`reference_wait_s`), counted and logged;
- a camera cloud that comes before its tick's joint states is held until that tick's correction, and one
  that comes after the IMU samples of later physics steps is put in the world frame with the estimate of
  its own tick (the fast loop's), not with the one those samples moved on;
- a cloud it rejects goes out empty, so that navigation, waiting for the tick's cloud, need not wait on.
"""
from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import Imu, JointState, PointCloud2

from ros_graph import QOS, nodes, probe
from rtl_common.ros_convert import cloud_to_points, points_to_cloud, seconds_of, stamp_of
from rtl_interfaces.msg import FootContacts, TrackingError
from rtl_sensing.cloud import CloudProcessor, load_cloud_config
from rtl_sensing.estimator import StateEstimator, load_estimator_config
from rtl_sim_bridge.go2_model import JOINT_NAMES, LEG_NAMES
from rtl_sim_bridge.sim_config import load_sim_config
from rtl_sim_bridge.simulator import Simulator

DT = 0.02
REFERENCE_WAIT_S = 0.6
VX = 4                     # index of vx in s_d


def test_error_uses_the_previous_ticks_reference_and_a_cloud_waits_for_its_tick() -> None:
    sim = Simulator(load_sim_config(overrides={"world": "flat", "seed": 0}))
    q, dq, _ = sim.joint_state()
    flags, force = sim.foot_contacts()
    points = sim.camera_points()
    assert len(points) > 100, "the camera sees the ground at the start pose"
    graph = [("sensing", "rtl_sensing.sensing_node", {"mode": "lockstep", "reference_wait_s": REFERENCE_WAIT_S})]
    with nodes(*graph) as procs, probe() as p:
        p.listen("/state/error", TrackingError)
        p.listen("/sensing/points_world", PointCloud2)
        pubs = {"joints": p.create_publisher(JointState, "/joint_states", QOS),
                "contacts": p.create_publisher(FootContacts, "/foot_contacts", QOS),
                "reference": p.create_publisher(TwistStamped, "/nav/reference", QOS),
                "cloud": p.create_publisher(PointCloud2, "/camera/points", QOS),
                "imu": p.create_publisher(Imu, "/imu", QOS)}
        errors, clouds = p.msgs["/state/error"], p.msgs["/sensing/points_world"]
        level = Imu()                       # standing still, level
        level.orientation.w, level.linear_acceleration.z = 1.0, 9.81

        def legs(k: int) -> None:
            """Tick k's IMU sample (from tick 1 on, as after the bridge's paused start), joints and contacts."""
            if k:
                level.header.stamp = stamp_of(k * DT)
                pubs["imu"].publish(level)
            js = JointState(name=list(JOINT_NAMES), position=q.tolist(), velocity=dq.tolist(), effort=[0.0] * 12)
            js.header.stamp = stamp_of(k * DT)
            fc = FootContacts(names=list(LEG_NAMES), in_contact=[bool(f) for f in flags], normal_force=force.tolist())
            fc.header.stamp = stamp_of(k * DT)
            pubs["joints"].publish(js)
            pubs["contacts"].publish(fc)

        def reference(k: int, vx: float) -> None:
            msg = TwistStamped()
            msg.header.stamp = stamp_of(k * DT)
            msg.twist.linear.x = vx
            pubs["reference"].publish(msg)

        def error_at(k: int) -> TrackingError | None:
            return next((m for m in errors if abs(seconds_of(m.header.stamp) - k * DT) < 1e-6), None)

        assert p.spin_until(lambda: all(pub.get_subscription_count() >= 1 for pub in pubs.values())
                            and p.count_publishers("/state/error") >= 1, 30.0, procs), "sensing did not come up"
        p.spin_for(0.5)
        legs(0)
        assert p.spin_until(lambda: error_at(0) is not None, 10.0, procs)
        assert error_at(0).s_d[VX] == 0.0                 # no reference yet: the default, ramped from 0
        # tick 1's legs before tick 0's reference: the error waits for that reference
        legs(1)
        p.spin_for(0.3)
        assert error_at(1) is None, "tick 1 was corrected before tick 0's reference came"
        reference(0, 0.3)
        assert p.spin_until(lambda: error_at(1) is not None, 10.0, procs)
        assert error_at(1).s_d[VX] == 0.3
        # in order: no wait
        reference(1, 0.25)
        p.spin_for(0.1)
        legs(2)
        assert p.spin_until(lambda: error_at(2) is not None, REFERENCE_WAIT_S / 2, procs)
        assert error_at(2).s_d[VX] == 0.25
        # a cloud of tick 5 before tick 5's legs: held until that tick is corrected
        reference(2, 0.2)
        legs(3)
        assert p.spin_until(lambda: error_at(3) is not None, 10.0, procs)
        reference(3, 0.2)
        legs(4)
        assert p.spin_until(lambda: error_at(4) is not None, 10.0, procs)
        pubs["cloud"].publish(points_to_cloud(points, 5 * DT, "camera_optical_frame"))
        p.spin_for(0.3)
        assert not clouds, "the cloud was put in the world frame before its tick's correction"
        reference(4, 0.2)
        legs(5)
        assert p.spin_until(lambda: error_at(5) is not None and clouds, 10.0, procs)
        assert seconds_of(clouds[0].header.stamp) == 5 * DT
        # the reference stops: tick 6 waits once for tick 5's, then goes on with the latest (counted, logged)
        legs(6)
        p.spin_for(REFERENCE_WAIT_S / 2)
        assert error_at(6) is None
        assert p.spin_until(lambda: error_at(6) is not None, 10.0, procs)
        assert error_at(6).s_d[VX] == 0.2
        assert p.spin_until(lambda: "no reference for this tick within the wait" in procs[0].output(), 5.0, procs), \
            procs[0].output()[-2000:]
        # and tick 7 does not wait again: the reference is no longer live
        legs(7)
        assert p.spin_until(lambda: error_at(7) is not None, REFERENCE_WAIT_S / 2, procs)
        # tick 7's cloud after IMU samples of the next physics steps (the robot yawing 0.3 rad)
        yaw = 0.3
        imu = Imu()
        imu.orientation.w, imu.orientation.z = math.cos(yaw / 2), math.sin(yaw / 2)
        imu.angular_velocity.z, imu.linear_acceleration.z = 2.0, 9.81
        samples = [7 * DT + 0.004 * (j + 1) for j in range(4)]
        for t in samples:
            imu.header.stamp = stamp_of(t)
            pubs["imu"].publish(imu)
        p.spin_for(0.3)
        pubs["cloud"].publish(points_to_cloud(points, 7 * DT, "camera_optical_frame"))
        assert p.spin_until(lambda: len(clouds) >= 2, 10.0, procs), procs[0].output()[-2000:]
        got = cloud_to_points(clouds[1])
        # a cloud the node rejects (nothing in the region of interest) goes out empty, with its stamp
        legs(8)
        assert p.spin_until(lambda: error_at(8) is not None, 10.0, procs)
        pubs["cloud"].publish(points_to_cloud(points + 100.0, 8 * DT, "camera_optical_frame"))
        assert p.spin_until(lambda: len(clouds) >= 3, 10.0, procs), procs[0].output()[-2000:]
        assert seconds_of(clouds[2].header.stamp) == 8 * DT and clouds[2].width == 0

    # offline: the same samples and corrections, then the cloud with tick 7's estimate, and with
    # the estimate the later samples moved on
    est = StateEstimator(load_estimator_config())
    for k in range(8):
        if k:
            est.predict(k * DT, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 9.81))
        est.correct(k * DT, q, dq, [bool(f) for f in flags])
    at_tick = est.estimate()
    for t in samples:
        est.predict(t, (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)), (0.0, 0.0, 2.0), (0.0, 0.0, 9.81))
    moved = est.estimate()
    cloud, wired = CloudProcessor(load_cloud_config()), cloud_to_points(points_to_cloud(points, 0.0, "camera"))
    want = cloud.process(wired, 7 * DT, at_tick.stamp, at_tick.position, at_tick.quat_wxyz).points
    wrong = cloud.process(wired, 7 * DT, moved.stamp, moved.position, moved.quat_wxyz).points
    assert len(wrong) != len(want) or np.abs(np.asarray(wrong) - np.asarray(want)).max() > 0.05, \
        "the later samples must move the estimate enough to tell the two apart"
    assert got.shape == np.asarray(want).shape
    np.testing.assert_allclose(got, np.asarray(want, dtype=np.float32), atol=1e-6)
