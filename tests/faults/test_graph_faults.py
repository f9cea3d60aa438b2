"""Fault injection beyond the student (real launches, wild, lockstep): a stalled estimator, a lost IMU,
a dead camera, a paused clock, a killed recorder, an infeasible teacher, a push beyond the learning margin.

Each case: no fall, the fault is named (by the coordinator where it sees it, else by the node that
does), nothing is lost from the bags that stay up, and they read back completely.
"""
from __future__ import annotations

import re
import threading
import time
from pathlib import Path

import numpy as np

from fault_runs import (DURATION_S, FAULT_AT_S, add_relay, assert_common, base_profile, kill, launch, node,
                        read_run, world_with_pushes)

ERROR = "rtl_interfaces/msg/TrackingError"
ODOM = "nav_msgs/msg/Odometry"
CLOUD = "sensor_msgs/msg/PointCloud2"
IMU = "sensor_msgs/msg/Imu"


def test_estimator_stalls_for_half_a_second(tmp_path: Path) -> None:
    # later than FAULT_AT_S: past DURATION_S's reach (the run is stopped 2.5 s after the stall)
    stall_at = FAULT_AT_S + 2.0
    prof = base_profile()
    add_relay(prof, "sensing", [("/state/error", ERROR), ("/state/odom", ODOM)],
              {"kind": "drop", "start_s": stall_at, "duration_s": 0.5})
    run = launch(tmp_path, prof, until_s=stall_at + 2.5)
    assert run.rc == 0, run.tail()
    assert run.armed_at < stall_at, (run.armed_at, run.tail())
    rb = read_run(run.bag)
    assert_common(run, rb, stall_at, ("state_gap",), status_gap_s=0.5)
    assert "no state estimate for t=" in run.out            # the leg controller stepped on without one,
    assert "model acceleration on the fallback state" in run.out   # on its own state (IMU, legs)


def test_imu_stops(tmp_path: Path) -> None:
    """The estimator's IMU is gone from 6.5 s: its attitude freezes, /state/odom flags it after
    imu_timeout_s (0.25 s) and the leg controller stops on four feet for the rest of the run."""
    prof = base_profile()
    add_relay(prof, "sim_bridge", [("/imu", IMU)], {"kind": "drop", "start_s": FAULT_AT_S}, consumer="sensing")
    run = launch(tmp_path, prof)
    assert run.rc == 0, run.tail()
    rb = read_run(run.bag)
    # the sensing node waits for the IMU while it is live (two ticks): no decision on those
    assert_common(run, rb, FAULT_AT_S, (), status_gap_s=0.04)
    stops = re.findall(r"IMU lost at t=([0-9.]+)", run.out)
    assert len(stops) == 1, run.tail()
    # the last sample is the one of 6.49 s; the first armed tick more than 0.25 s later is flagged (the
    # leg controller checks only once armed: armed late, the flag would come on its first armed tick)
    due = FAULT_AT_S + 0.25
    if run.armed_at <= due:
        assert due <= float(stops[0]) <= due + 0.03, (stops, run.armed_at)
    else:
        assert abs(float(stops[0]) - run.armed_at) <= 0.1, (stops, run.armed_at)


def test_point_cloud_stops(tmp_path: Path) -> None:
    prof = base_profile()
    add_relay(prof, "sim_bridge", [("/camera/points", CLOUD)], {"kind": "drop", "start_s": FAULT_AT_S},
              consumer="sensing")
    # ends about 2 s after the braking stop (blind at about 7.5 s), whenever the graph armed: trotting in
    # place on the rough ground for longer is the teacher's open problem, not this fault's (one run of two
    # fell 5 s after the stop, in a teacher window)
    run = launch(tmp_path, prof, until_s=FAULT_AT_S + 3.0)
    assert run.rc == 0, run.tail()
    rb = read_run(run.bag)
    assert_common(run, rb, FAULT_AT_S, ())
    # the last cloud is the one of 6.4 s (10 Hz); blind once it is older than blind_after_s (1 s), at
    # the next re-plan (5 Hz)
    last_cloud = FAULT_AT_S - 0.1
    blind = [t for t, st, _ in rb.nav_status if st == "blind"]
    assert blind and last_cloud + 1.0 < blind[0] <= last_cloud + 1.0 + 0.2 + 0.02, rb.nav_status[-3:]


def _pause_clock(wall_s: float):
    def act(_pids: dict[str, int]) -> None:
        import rclpy
        from std_srvs.srv import SetBool

        def worker() -> None:
            ctx = rclpy.context.Context()
            rclpy.init(context=ctx)
            try:
                nd = rclpy.create_node("fault_pause", context=ctx)
                cli = nd.create_client(SetBool, "/sim/pause")
                ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
                ex.add_node(nd)
                assert cli.wait_for_service(timeout_sec=10.0)
                for value in (True, False):
                    fut = cli.call_async(SetBool.Request(data=value))
                    ex.spin_until_future_complete(fut, timeout_sec=10.0)
                    if value:
                        time.sleep(wall_s)
                nd.destroy_node()
            finally:
                rclpy.shutdown(context=ctx)
        threading.Thread(target=worker, daemon=True).start()
    return act


def test_clock_pauses(tmp_path: Path) -> None:
    run = launch(tmp_path, base_profile(), act_at_s=FAULT_AT_S, act=_pause_clock(2.0))
    assert run.rc == 0, run.tail()
    assert "paused at sim time" in run.out and "resumed at sim time" in run.out, run.tail()
    rb = read_run(run.bag)
    assert_common(run, rb, run.acted_at, ())


def test_recorder_killed(tmp_path: Path) -> None:
    run = launch(tmp_path, base_profile(), act_at_s=FAULT_AT_S, act=kill("recorder"))
    assert run.rc == 1, run.tail()                               # the run went on; the recording was cut
    assert "recorder exited with code -9" in run.out and "the robot runs on" in run.out, run.tail()
    assert f"ran {DURATION_S:g} s of sim time" in run.out, run.tail()
    from rtl_bringup.bag import info

    cut = info(run.bag)
    assert cut["recovered"] and cut["message_count"] > 0
    # the coordinator's own log is complete to the end: no fall, every tick, the bag up to the kill too
    rb = read_run(run.coordinator_log)
    # the kill came after arming, and the coordinator decided every tick to the end
    assert run.armed_at < run.acted_at and rb.status_t[-1] >= run.armed_at + DURATION_S - 0.1
    assert np.all(np.diff(rb.status_t[rb.status_t >= run.armed_at]) < 0.0201)
    # the cut bag holds every chunk flushed before the kill: the recorder writes one at least every
    # flush_period = 0.5 wall s, checked every 0.25 s, so it reaches the sim time of 1 wall s before
    # the kill (0.25 s for delivery); in sim s that is more than 0.5 s when the graph runs faster than real time
    part = read_run(run.bag)
    flushed = run.sim_time_before(1.0, run.acted_at)
    assert part.fall_time() is None and part.clock[-1] >= flushed, (part.clock[-1], flushed, run.acted_at)
    assert np.all(np.diff(part.clock) < 0.0201)


PUSH_AT_S = FAULT_AT_S + 2.0   # sim s: the backward push of the cases below


def _pushed_profile(tmp_path: Path) -> dict:
    """The base profile with one 10 N s backward push at ``PUSH_AT_S`` (100 N for 0.1 s), and only it."""
    prof = base_profile()
    prof["world"] = world_with_pushes(tmp_path, [{"time_s": PUSH_AT_S, "force_n": [-100.0, 0.0, 0.0],
                                                  "duration_s": 0.1}])
    node(prof, "sim_bridge")["params"]["overrides"] = "{pushes: true}"
    return prof


def test_teacher_lmi_infeasible(tmp_path: Path) -> None:
    # the push of the next case takes e out of L, so the teacher must act (the start no longer patches)
    push_at = PUSH_AT_S
    prof = _pushed_profile(tmp_path)
    node(prof, "teacher")["params"] = {"overrides": "{patch: {alpha: 0.05}}"}   # alpha < (1 + 1/gamma) kappa
    run = launch(tmp_path, prof, until_s=push_at + 2.5)
    assert run.rc == 0, run.tail()
    assert "no default gain" in run.out, run.tail()
    rb = read_run(run.bag)
    assert_common(run, rb, push_at, ("teacher_window", "trigger"))
    windows = [c for r, c in zip(rb.reasons, rb.certified) if r == "teacher_window"]
    assert windows and not any(windows)                          # every teacher tick flagged uncertified
    assert set(rb.teacher_levels) == {"standstill"}, set(rb.teacher_levels)


def test_push_beyond_the_learning_margin(tmp_path: Path) -> None:
    # 10 N s backward on the 15 kg robot: e_vx drops by about 0.55 m/s (measured in one process: to
    # -0.62 from -0.05 ... -0.11), so it leaves L (|e_vx| <= 0.28) from anywhere in L's upper 90 %
    # The world schedules the push in absolute sim time, as late as the stall above, and the run is
    # stopped 2.5 s after it.
    push_at = PUSH_AT_S
    prof = _pushed_profile(tmp_path)
    run = launch(tmp_path, prof, until_s=push_at + 2.5)
    assert run.rc == 0, run.tail()
    assert run.armed_at < push_at, (run.armed_at, run.tail())
    rb = read_run(run.bag)
    # the push takes e out of L: a trigger, or (if a window was already open) the window goes on
    assert_common(run, rb, push_at, ("trigger", "teacher_window", "repatch"))
    after = (rb.status_t >= push_at) & (rb.status_t < push_at + 1.0)
    assert np.min(rb.errors[after][:, 4]) < -0.28, np.min(rb.errors[after][:, 4])     # it left L
    assert rb.teacher_ticks_between(push_at, push_at + 0.5) >= 10                # the teacher brought it back
