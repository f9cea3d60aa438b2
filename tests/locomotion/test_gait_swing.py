"""Trot schedule, contact-state correction, Raibert footholds and swing trajectories."""
from __future__ import annotations

import numpy as np
import pytest

from rtl_locomotion.gait import EARLY, HOLD, LATE, LOST, STANCE, SWING, TrotGait
from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.swing import GroundPlane, LegGeometry, SwingPlanner, raibert_offset, swing_point
from rtl_sim_bridge.go2_model import load_robot_config

DT = 0.02
ALL = np.ones(4, dtype=bool)


@pytest.fixture()
def cfg():
    return load_locomotion_config()


def test_trot_schedule_and_durations(cfg):
    gait = TrotGait(cfg.gait)
    assert gait.stance_duration == pytest.approx(0.25) and gait.swing_duration == pytest.approx(0.25)
    gs = gait.update(10.0, ALL)
    # FR and RL start in stance, FL and RR in swing (offsets 0, .5, .5, 0)
    assert gs.scheduled_stance.tolist() == [True, False, False, True]
    assert gs.mode == (STANCE, SWING, SWING, STANCE) and gs.lift_off.tolist() == [False, True, True, False]
    gs = gait.update(10.26, ALL)             # half a cycle later the pairs have swapped
    assert gs.scheduled_stance.tolist() == [False, True, True, False]
    assert gs.lift_off.tolist() == [True, False, False, True]
    np.testing.assert_allclose(gait.phases(10.5)[0], [0.0, 0.5, 0.5, 0.0], atol=1e-9)


def _run(gait, times, contacts_fn):
    return [gait.update(t, contacts_fn(t)) for t in times]


def test_early_touchdown_ends_the_swing_only_late_in_the_swing(cfg):
    gait = TrotGait(cfg.gait)
    gait.update(0.0, ALL)
    # FL (index 1) swings during [0, 0.25); contact at 20 % of the swing is ignored ...
    gs = gait.update(0.05, np.array([True, True, False, True]))
    assert gs.mode[1] == SWING and not gs.loaded[1]
    # ... a contact after 55 % ends it: loaded as EARLY, and it stays a stance leg
    gs = gait.update(0.16, np.array([True, True, False, True]))
    assert gs.mode[1] == EARLY and gs.loaded[1]
    gs = gait.update(0.26, np.array([False, True, True, False]))
    assert gs.mode[1] == STANCE


def test_late_touchdown_is_unloaded_until_contact(cfg):
    gait = TrotGait(cfg.gait)
    gait.update(0.0, ALL)
    gait.update(0.2, np.array([True, False, False, True]))
    # at 0.26 FL and RR are due in stance; FL has no contact yet -> LATE, not loaded
    gs = gait.update(0.26, np.array([True, False, True, True]))
    assert gs.mode[1] == LATE and not gs.loaded[1] and gs.late_time[1] == pytest.approx(0.01, abs=1e-9)
    assert gs.mode[2] == STANCE and gs.loaded[2]
    gs = gait.update(0.30, np.array([True, False, True, True]))
    assert gs.mode[1] == LATE and gs.late_time[1] == pytest.approx(0.05, abs=1e-9)
    gs = gait.update(0.32, np.array([True, True, True, True]))
    assert gs.mode[1] == STANCE and gs.loaded[1]


def test_lost_contact_stays_loaded_and_lift_off_waits_for_support(cfg):
    gait = TrotGait(cfg.gait)
    gait.update(0.0, ALL)
    gs = gait.update(0.1, np.array([False, False, False, True]))   # FR bounced off in mid-stance
    assert gs.mode[0] == LOST and gs.loaded[0]
    # at 0.26 FR and RL are due to lift, but FL and RR have not touched down: lift-off is held
    gs = gait.update(0.26, np.array([True, False, False, True]))
    assert gs.mode[0] == HOLD and gs.mode[3] == HOLD and gs.loaded[0] and gs.loaded[3]
    assert not gs.lift_off.any()
    gs = gait.update(0.28, np.array([True, True, True, True]))     # the new pair is down: lift now
    assert gs.mode[0] == SWING and gs.mode[3] == SWING and gs.lift_off[0] and gs.lift_off[3]
    # the delayed swing runs in the time left: progress restarts at 0, duration shortened
    assert gs.swing_progress[0] == pytest.approx(0.0) and gs.swing_time[0] == pytest.approx(0.25 - 0.03)
    # the hold is bounded: without support the leg lifts after liftoff_max_delay of the swing
    gait2 = TrotGait(cfg.gait)
    gait2.update(0.0, ALL)
    modes = [gait2.update(t, np.array([True, False, False, True])).mode[0] for t in (0.26, 0.30, 0.34)]
    assert modes[0] == HOLD and modes[-1] == SWING


def test_pure_schedule_without_contact_correction(cfg):
    cfg.gait.late_touchdown = False
    cfg.gait.liftoff_min_support = 0
    gait = TrotGait(cfg.gait)
    gait.update(0.0, ALL)
    gs = gait.update(0.26, np.zeros(4, dtype=bool))
    assert gs.loaded.tolist() == [False, True, True, False]


def test_raibert_offset_is_clipped(cfg):
    sw = cfg.swing
    np.testing.assert_allclose(raibert_offset(np.array([0.4, 0.0]), np.zeros(2), 0.25, sw), [0.05, 0.0])
    np.testing.assert_allclose(raibert_offset(np.array([5.0, -5.0]), np.zeros(2), 0.25, sw), [0.15, -0.08])
    np.testing.assert_allclose(raibert_offset(np.array([0.0, 0.0]), np.array([0.1, 0.0]), 0.25, sw),
                               [sw.velocity_feedback * 0.1, 0.0])


def test_swing_trajectory_endpoints_apex_and_velocity(cfg):
    p0, p1 = np.array([0.0, 0.0, 0.02]), np.array([0.2, 0.05, 0.02])
    apex, dur = 0.08, 0.25
    pos0, vel0 = swing_point(p0, p1, 0.0, dur, apex, 0.8)
    pos1, vel1 = swing_point(p0, p1, 1.0, dur, apex, 0.8)
    np.testing.assert_allclose(pos0, p0)
    np.testing.assert_allclose(pos1, p1)
    np.testing.assert_allclose(vel0, 0.0, atol=1e-12)
    np.testing.assert_allclose(vel1, 0.0, atol=1e-12)
    mid, _ = swing_point(p0, p1, 0.5, dur, apex, 0.8)
    assert mid[2] == pytest.approx(0.02 + apex)
    late, _ = swing_point(p0, p1, 0.85, dur, apex, 0.8)
    np.testing.assert_allclose(late[:2], p1[:2])          # xy arrives first, then straight down
    # velocity is the time derivative of position
    s, h = 0.37, 1e-6
    v_num = (swing_point(p0, p1, s + h, dur, apex, 0.8)[0] - swing_point(p0, p1, s - h, dur, apex, 0.8)[0]) / (2 * h * dur)
    np.testing.assert_allclose(swing_point(p0, p1, s, dur, apex, 0.8)[1], v_num, atol=1e-6)


def test_foothold_and_ground_plane(cfg):
    robot = load_robot_config()
    geom = LegGeometry.from_robot(robot)
    planner = SwingPlanner(cfg.swing, geom, np.asarray(robot.max_joint_speeds))
    ground = GroundPlane(geom.foot_radius, True)
    base = np.array([1.0, 2.0, 0.33])
    ground.update(np.zeros((4, 3)), np.zeros(4, dtype=bool), base[2] - 0.30)
    assert ground.foot_z(0.0, 0.0) == pytest.approx(0.03 + geom.foot_radius)   # before contacts: base z - h
    feet = np.array([[1.2, 1.86, 0.05], [1.2, 2.14, 0.05], [0.8, 1.86, 0.01], [0.8, 2.14, 0.01]])
    ground.update(feet, ALL, 0.03)
    assert ground.foot_z(1.0, 2.0) == pytest.approx(0.03)                      # plane through the feet
    assert ground.foot_z(1.4, 2.0) == pytest.approx(0.07)
    end = planner.foothold(0, base, np.eye(3), 0.0, np.array([0.4, 0.0, 0.0]), 0.0, 0.4, ground, 0.1, 0.25)
    hip_x = base[0] + geom.hips[0][0] + 0.4 * 0.1
    assert end[0] == pytest.approx(hip_x + 0.4 * 0.25 / 2)                      # Raibert: v T_stance / 2
    assert end[1] == pytest.approx(base[1] + geom.hips[0][1] - geom.l1)         # under the thigh joint
    assert end[2] == pytest.approx(ground.foot_z(end[0], end[1]) - cfg.swing.touchdown_depth)
