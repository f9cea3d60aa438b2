"""The sim bridge over real DDS, across processes: rates, standing, determinism, bad commands."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2
from std_srvs.srv import SetBool

from ros_graph import nodes, probe
from rtl_common.ros_convert import seconds_of
from rtl_interfaces.msg import FootContacts, JointCommands, SimStatus
from rtl_interfaces.srv import ResetSim, StepSim
from rtl_sim_bridge.go2_model import JOINT_NAMES, load_robot_config
from rtl_sim_bridge.sim_config import load_sim_config

BRIDGE = "rtl_sim_bridge.bridge_node"
HOLD = ("joint_hold", "rtl_locomotion.joint_hold_node", {})
CFG = load_sim_config()


def secs(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def bridge(**params) -> tuple[str, str, dict]:
    return ("sim_bridge", BRIDGE, params)


def call(p, srv_type, name: str, request, procs, timeout: float = 20.0):
    client = p.create_client(srv_type, name)
    assert p.spin_until(client.service_is_ready, timeout, procs), f"service {name} not available"
    future = client.call_async(request)
    assert p.spin_until(future.done, timeout, procs), f"service {name} did not answer"
    return future.result()


def test_every_topic_at_its_configured_rate_realtime() -> None:
    topics = {
        "/clock": (Clock, CFG.rates.control_hz),
        "/imu": (Imu, CFG.rates.imu_hz),
        "/joint_states": (JointState, CFG.rates.joint_states_hz),
        "/foot_contacts": (FootContacts, CFG.rates.foot_contacts_hz),
        "/camera/points": (PointCloud2, CFG.camera.rate_hz),
        "/sim/ground_truth/odom": (Odometry, CFG.rates.ground_truth_hz),
        "/sim/status": (SimStatus, CFG.rates.status_hz),
    }
    with nodes(bridge(mode="realtime"), HOLD) as procs, probe() as p:
        for topic, (msg_type, _) in topics.items():
            p.listen(topic, msg_type)
        assert p.spin_until(lambda: all(p.msgs[t] for t in topics), 30.0, procs), \
            f"silent topics: {[t for t in topics if not p.msgs[t]]}"
        p.spin_for(1.0)
        p.clear()
        window = 5.0
        p.spin_for(window + 1.0)                     # the window, and what is still in flight after it
        # counted by their stamps over `window` s of sim time (real time here: the bridge's own
        # real-time factor is checked below), not by when the probe read them: a probe that stalls reads
        # a burst afterwards (once 283 /clock messages in a 5 s wall window)
        t0 = _stamp(p.msgs["/clock"][0])
        t1 = t0 + window
        assert _stamp(p.msgs["/clock"][-1]) >= t1, "the window's last messages did not arrive"
        for topic, (_, hz) in topics.items():
            measured = sum(1 for m in p.msgs[topic] if t0 <= _stamp(m) < t1) / window
            assert abs(measured - hz) <= 0.1 * hz, f"{topic}: {measured:.1f} Hz, configured {hz} Hz"
        cloud = p.msgs["/camera/points"][-1]
        assert cloud.width > 100 and cloud.point_step == 12 and [f.name for f in cloud.fields] == ["x", "y", "z"]
        pts = np.frombuffer(bytes(cloud.data), np.float32).reshape(-1, 3)
        assert np.all(np.isfinite(pts)) and np.all(pts[:, 2] > 0), "optical frame: z forward"
        js = p.msgs["/joint_states"][-1]
        assert list(js.name) == list(JOINT_NAMES) and len(js.position) == 12
        contacts = p.msgs["/foot_contacts"][-1]
        assert list(contacts.in_contact) == [True] * 4, "standing: four feet down"
        imu = p.msgs["/imu"][-1]
        assert 9.0 < imu.linear_acceleration.z < 10.6, "specific force reads +g up at rest"
        assert abs(p.msgs["/sim/status"][-1].real_time_factor - 1.0) < 0.1


def _stamp(msg) -> float:  # noqa: ANN001 - any stamped message, or a Clock
    return seconds_of(msg.clock if isinstance(msg, Clock) else msg.header.stamp)


def _stand(seconds: float, seed: int = 0, world: str = "wild") -> list[Odometry]:
    """Lockstep run under the joint hold, started paused so the first tick is deterministic."""
    with nodes(bridge(mode="lockstep", world=world, seed=seed, overrides="{start_paused: true}"), HOLD) as procs, \
            probe() as p:
        p.listen("/sim/ground_truth/odom", Odometry)
        p.listen("/joint_commands", JointCommands)
        ready = lambda: (p.count_publishers("/joint_commands") >= 1 and p.count_subscribers("/joint_states") >= 1  # noqa: E731
                         and p.count_publishers("/sim/ground_truth/odom") >= 1)
        assert p.spin_until(ready, 30.0, procs), "joint hold not discovered"
        assert call(p, SetBool, "/sim/pause", SetBool.Request(data=False), procs).success
        end_stamp = seconds - 1e-6
        assert p.spin_until(lambda: p.msgs["/sim/ground_truth/odom"]
                            and secs(p.msgs["/sim/ground_truth/odom"][-1].header.stamp) >= end_stamp,
                            seconds * 10 + 30.0, procs), "lockstep run did not finish"
        return list(p.msgs["/sim/ground_truth/odom"])


def test_robot_stands_10_s_under_joint_hold_in_the_wild_world() -> None:
    odom = _stand(10.0)
    z = np.array([m.pose.pose.position.z for m in odom])
    stamps = np.array([secs(m.header.stamp) for m in odom])
    assert stamps[-1] >= 10.0 - 1e-6 and np.all(np.diff(stamps) >= 0)  # tick 0 is re-offered on resume
    assert z.min() > 0.25, f"base dropped to {z.min():.3f} m"


def test_same_seed_same_ground_truth_trajectory() -> None:
    a = _stand(2.0, seed=3)
    b = _stand(2.0, seed=3)
    ta = {secs(m.header.stamp): m.pose.pose.position for m in a}
    tb = {secs(m.header.stamp): m.pose.pose.position for m in b}
    common = sorted(set(ta) & set(tb))
    # The probe may still be matching the bridge's writer for the first few hundred ms of a run (seen:
    # nothing from 0.08 to 0.46 s), so the samples compared are those of the last 1.5 s, and both runs
    # must have all but 10 % of them.
    late = [t for t in common if t >= 0.5]
    assert len(late) >= 0.9 * 1.5 * CFG.rates.ground_truth_hz, f"{len(late)} common samples after 0.5 s"
    diff = max(max(abs(ta[t].x - tb[t].x), abs(ta[t].y - tb[t].y), abs(ta[t].z - tb[t].z)) for t in common)
    assert diff < 1e-9, f"trajectories differ by {diff} m"


def _command(**changes) -> JointCommands:
    robot = load_robot_config()
    msg = JointCommands(name=list(JOINT_NAMES), q=list(robot.stand_pose), dq=[0.0] * 12, kp=[50.0] * 12,
                        kd=[3.5] * 12, tau_ff=[0.0] * 12)
    for key, value in changes.items():
        setattr(msg, key, value)
    return msg


BAD_COMMANDS = {
    "nan": (dict(q=[math.nan] + list(load_robot_config().stand_pose)[1:]), "non-finite"),
    "inf": (dict(tau_ff=[math.inf] + [0.0] * 11), "non-finite"),
    "count": (dict(name=list(JOINT_NAMES)[:11]), "expected 12 joint names"),
    "unknown": (dict(name=["FR_knee_joint"] + list(JOINT_NAMES)[1:]), "unknown joint name"),
    "q_limit": (dict(q=[2.0] + list(load_robot_config().stand_pose)[1:]), "outside the joint range"),
    "torque_limit": (dict(tau_ff=[100.0] + [0.0] * 11), "above the torque limit"),
    "negative_kp": (dict(kp=[-1.0] + [50.0] * 11), "'kp'"),
}


def test_bad_commands_rejected_counted_and_damping_timeout() -> None:
    with nodes(bridge(mode="realtime", overrides="{camera_enabled: false}")) as procs, probe() as p:
        p.listen("/sim/status", SimStatus)
        pub = p.create_publisher(JointCommands, "/joint_commands", 10)
        assert p.spin_until(lambda: pub.get_subscription_count() > 0 and p.msgs["/sim/status"], 30.0, procs)
        base = p.msgs["/sim/status"][-1].rejected_commands
        for i, (case, (changes, reason)) in enumerate(BAD_COMMANDS.items(), start=1):
            pub.publish(_command(**changes))
            ok = p.spin_until(lambda: p.msgs["/sim/status"][-1].rejected_commands >= base + i, 5.0, procs)
            status = p.msgs["/sim/status"][-1]
            assert ok, f"{case}: not counted (count {status.rejected_commands})"
            assert status.rejected_commands == base + i
            assert reason in status.last_reject_reason, f"{case}: reason '{status.last_reject_reason}'"
        assert p.msgs["/sim/status"][-1].damping, "no valid command yet: motors damped"
        # Valid commands at 50 Hz: damping off; then silence: damping on after the 100 ms timeout.
        last_stamp = 0.0
        for _ in range(50):
            pub.publish(_command())
            p.spin_for(0.02)
        assert not p.msgs["/sim/status"][-1].damping, "valid commands must end damping"
        n_before = len(p.msgs["/sim/status"])
        last_stamp = secs(p.msgs["/sim/status"][-1].header.stamp)
        assert p.spin_until(lambda: p.msgs["/sim/status"][-1].damping, 5.0, procs)
        first = next(m for m in p.msgs["/sim/status"][n_before:] if m.damping)
        delay = secs(first.header.stamp) - last_stamp
        assert delay <= CFG.motor.command_timeout_s + 2.0 / CFG.rates.status_hz + 0.05, f"damping after {delay:.3f} s"
        assert "FR_hip_joint" in procs[0].output() or "rejected" in procs[0].output(), "reject reason logged"


def test_services_pause_step_reset() -> None:
    with nodes(bridge(mode="realtime", overrides="{camera_enabled: false}")) as procs, probe() as p:
        p.listen("/clock", Clock)
        assert call(p, SetBool, "/sim/pause", SetBool.Request(data=True), procs).success
        p.spin_for(0.3)
        before = call(p, StepSim, "/sim/step", StepSim.Request(steps=0), procs).physics_steps
        p.spin_for(0.3)
        res = call(p, StepSim, "/sim/step", StepSim.Request(steps=25), procs)
        assert res.success and res.physics_steps == before + 25, "paused: only explicit steps advance"
        res = call(p, ResetSim, "/sim/reset", ResetSim.Request(use_seed=True, seed=5), procs)
        assert res.success and "seed 5" in res.message
        assert call(p, StepSim, "/sim/step", StepSim.Request(steps=0), procs).physics_steps == 0
        assert call(p, SetBool, "/sim/pause", SetBool.Request(data=False), procs).success
        p.clear()
        p.spin_for(0.5)
        assert p.msgs["/clock"], "resumed: the clock runs again"


def test_bad_world_yaml_fails_at_start_naming_the_key(tmp_path) -> None:
    bad = tmp_path / "bad_world.yaml"
    bad.write_text("terrain:\n  resolution: -1\n")
    with nodes(bridge(world=str(bad))) as procs:
        deadline = time.monotonic() + 30
        while procs[0].alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not procs[0].alive(), "bridge must refuse a bad world"
        assert procs[0].proc.returncode == 2
        assert "bad_world.yaml" in procs[0].output() and "terrain" in procs[0].output()


@pytest.mark.parametrize("world", ["flat", "wild"])
def test_standing_in_every_world(world: str) -> None:
    odom = _stand(2.0, world=world)
    assert min(m.pose.pose.position.z for m in odom) > 0.25
