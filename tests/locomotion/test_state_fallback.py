"""The leg controller's fallback state for ticks without an estimate (a stalled estimator)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_bringup.fast_loop import FastLoop, LoopOptions
from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT, LearningStudent
from rtl_locomotion.state import RobotState, quat_to_rpy
from rtl_locomotion.state_fallback import StateFallback
from rtl_locomotion.student.config import load_student_config

G = 9.81


def _state(v=(0.4, 0.0, 0.0), h=0.3, xy=(1.0, 2.0)) -> RobotState:
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    return RobotState(stamp=1.0, position=np.array([xy[0], xy[1], h]), height=h, quat_wxyz=quat, rpy=quat_to_rpy(quat),
                      v_world=np.array(v, float), w_body=np.zeros(3))


def test_nothing_before_an_anchor_then_it_dead_reckons_from_the_anchor() -> None:
    fb = StateFallback()
    assert fb.state(0.5) is None                       # no estimate ever: the caller keeps its own rule
    level = (1.0, 0.0, 0.0, 0.0)
    fb.imu(0.99, level, (0.0, 0.0, 0.0), (0.0, 0.0, G))
    fb.anchor(_state())
    for k in range(1, 11):                             # 0.1 s of IMU at 100 Hz, level, 1 m/s^2 forward
        fb.imu(0.99 + 0.01 * k, level, (0.0, 0.0, 0.0), (1.0, 0.0, G))
    s = fb.state(1.1)
    assert s is not None and fb.gap_ticks == 1
    np.testing.assert_allclose(s.v_world, [0.4 + 0.1, 0.0, 0.0], atol=1e-9)
    assert s.height == pytest.approx(0.3, abs=1e-9)
    # x integrates the velocity sample by sample from the anchor's x
    assert s.position[0] == pytest.approx(1.0 + sum(0.01 * (0.4 + 0.01 * k) for k in range(1, 11)), abs=1e-9)
    assert s.position[1] == pytest.approx(2.0, abs=1e-9)


def test_attitude_and_rates_are_the_imus_not_the_anchors() -> None:
    fb = StateFallback()
    fb.anchor(_state())
    roll = 0.2
    quat = (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)
    # the specific force of a body at rest, rolled: gravity seen in the tilted axes
    acc = (0.0, G * math.sin(roll), G * math.cos(roll))
    fb.imu(1.01, quat, (0.5, 0.0, 0.0), acc)
    fb.imu(1.02, quat, (0.5, 0.0, 0.0), acc)
    s = fb.state(1.02)
    assert s.rpy[0] == pytest.approx(roll, abs=1e-9) and s.w_body[0] == pytest.approx(0.5)
    np.testing.assert_allclose(s.v_world, [0.4, 0.0, 0.0], atol=1e-9)   # no acceleration in the world


def _stalled_run(seed: int, stale: bool) -> object:
    st = LearningStudent(load_student_config(overrides={"learner": {"mode": "inline"}}), learn=False)
    st.load(DEFAULT_CHECKPOINT)
    loop = FastLoop(LoopOptions(world="wild", seed=seed, max_time_s=14.0, state_stalls=((12.0, 0.5),)), st)
    if stale:   # the rule the node had: step on the last estimate (here with the model acceleration)
        last: dict[str, RobotState] = {}
        anchor = loop.fallback.anchor
        loop.fallback.anchor = lambda s: (last.__setitem__("s", s), anchor(s))[1]
        loop.fallback.state = lambda t: last["s"]
    try:
        return loop.run_episode(keep_records=True)
    finally:
        loop.close()


def test_a_half_second_estimator_stall_while_walking_the_wild_course() -> None:
    """Seed 1 at 12 s (walking, turning towards a waypoint): the last estimate brings the robot down
    within the stall; the fallback state keeps it up."""
    res = _stalled_run(1, stale=False)
    missing = [r for r in res.records if r.reason == "state_missing"]
    assert not res.fell and res.sim_time == pytest.approx(14.0, abs=0.03)
    assert len(missing) == 25 and {r.source for r in missing} == {"model"}
    assert missing[0].t == pytest.approx(12.0, abs=1e-6)
    # the coordinator sees the gap, and the teacher acts on the first tick back
    back = res.records[res.records.index(missing[-1]) + 1]
    assert back.source == "teacher" and "state_gap" in back.reason
    stale = _stalled_run(1, stale=True)
    assert stale.fell and 12.0 < stale.fall_time < 13.5


def test_bad_stalls_are_refused() -> None:
    with pytest.raises(ValueError, match="start_s > 0"):
        FastLoop(LoopOptions(world="flat", navigation=False, state_stalls=((0.0, 0.5),)))
    with pytest.raises(ValueError, match="state_source"):
        FastLoop(LoopOptions(world="flat", navigation=False, state_source="ground_truth", state_stalls=((1.0, 0.5),)))


def _imu_lost_run(seed: int, timeout_s: float) -> object:
    st = LearningStudent(load_student_config(overrides={"learner": {"mode": "inline"}}), learn=False)
    st.load(DEFAULT_CHECKPOINT)
    loop = FastLoop(LoopOptions(world="wild", seed=seed, max_time_s=17.0, imu_outages=((12.0, 5.0),),
                                sim_overrides={"pushes": False}), st)
    loop.estimator.cfg.imu_timeout_s = timeout_s
    try:
        return loop.run_episode(keep_records=True)
    finally:
        loop.close()


def test_a_lost_imu_stops_the_robot_on_four_feet() -> None:
    """Seed 1, the IMU gone from 12 s: walking on the frozen attitude falls within two seconds; the stop
    once the attitude is stale (``imu_timeout_s``) stands for the remaining 4.7 s."""
    res = _imu_lost_run(1, 0.25)
    stopped = [r for r in res.records if r.reason == "attitude_stale"]
    assert not res.fell and res.sim_time == pytest.approx(17.0, abs=0.03)
    # the last sample is the one of 11.99 s: the first tick more than 0.25 s after it stops, for good
    assert stopped and stopped[0].t == pytest.approx(12.26, abs=0.011) and stopped[-1] is res.records[-1]
    assert len(stopped) == len([r for r in res.records if r.t >= stopped[0].t])
    walking = _imu_lost_run(1, 0.0)
    assert walking.fell and 12.0 < walking.fall_time < 14.0
