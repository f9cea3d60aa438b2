"""Observation and action normalisation: wrap, scales, clipping, unit <-> physical round trips."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.student.config import load_student_config
from rtl_locomotion.student.normalization import (ActionNormalizer, Normalization, ObservationNormalizer,
                                                  build_observation, wrap_angle)

CFG = load_student_config()
ACT = ActionNormalizer.from_config(CFG.action)
OBS = ObservationNormalizer.from_config(CFG.observation)
finite = st.floats(-1e3, 1e3, allow_nan=False)


def test_action_scale_is_the_action_set():
    np.testing.assert_array_equal(ACT.scale, [10, 10, 10, 20, 20, 20])
    loco = load_locomotion_config()   # the student's A must be the walking layer's A
    assert (CFG.action.max_lin, CFG.action.max_ang) == (loco.action_set.max_lin, loco.action_set.max_ang)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6))
def test_unit_physical_unit_round_trip(u):
    u = np.array(u)
    a = ACT.to_physical(u)
    assert ACT.in_action_set(a)
    np.testing.assert_allclose(ACT.to_unit(a), u, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6))
def test_physical_unit_physical_round_trip(frac):
    a = np.array(frac) * ACT.scale          # any point of A
    np.testing.assert_allclose(ACT.to_physical(ACT.to_unit(a)), a, atol=1e-9)


def test_to_unit_projects_outside_points_onto_A():
    a = np.array([25.0, -11.0, 0.0, 40.0, -19.0, 0.5])
    u = ACT.to_unit(a)
    np.testing.assert_allclose(u, [1.0, -1.0, 0.0, 1.0, -0.95, 0.025])
    np.testing.assert_allclose(ACT.to_unit(a, clip=False)[:2], [2.5, -1.1])
    assert not ACT.in_action_set(a)
    assert ACT.to_unit(np.zeros((5, 6))).shape == (5, 6)
    with pytest.raises(ValueError):
        ACT.to_unit(np.zeros(5))


@settings(max_examples=300, deadline=None)
@given(finite)
def test_wrap_angle_range(x):
    y = wrap_angle(x)
    assert -math.pi < y <= math.pi
    assert math.isclose(math.cos(y), math.cos(x), abs_tol=1e-9) and math.isclose(math.sin(y), math.sin(x), abs_tol=1e-9)


def test_wrap_angle_edges():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


def test_observation_scales_and_clip():
    e = np.array([0.15, 0.35, -0.35, 0.0, 0.4, -0.2, 0.1, 1.0, -0.5, 0.25])
    o_n = OBS.observe(2.5, -3 * math.pi / 2, e)        # psi wraps to +pi/2
    assert o_n.dtype == np.float32 and o_n.shape == (12,)
    np.testing.assert_allclose(o_n, [0.5, 0.5, 1, 1, -1, 0, 1, -0.5, 0.25, 1, -0.5, 0.25], atol=1e-6)
    far = OBS.observe(1000.0, 0.0, np.full(10, 100.0))
    assert far.max() == pytest.approx(CFG.observation.clip)
    np.testing.assert_allclose(OBS.denormalize(o_n)[2:], e, atol=1e-6)
    assert OBS.normalize(np.zeros((4, 12))).shape == (4, 12)
    with pytest.raises(ValueError):
        build_observation(1.0, 0.0, np.zeros(9))


def test_normalization_dict_round_trip_and_mismatch():
    n = Normalization.from_config(CFG)
    m = Normalization.from_dict(n.to_dict())
    assert n.mismatch(m) is None
    other = load_student_config(overrides={"action": {"max_lin": 5.0}})
    diff = n.mismatch(Normalization.from_config(other))
    assert diff is not None and diff.startswith("action_scale")


def test_waypoint_observation_from_pose_and_goal() -> None:
    import math

    from rtl_locomotion.student.normalization import waypoint_observation

    e = np.arange(10, dtype=float)
    o = waypoint_observation((1.0, 1.0, 0.0), (4.0, 1.0), e)
    assert o[0] == 3.0 and o[1] == 0.0 and np.array_equal(o[2:], e)
    o = waypoint_observation((0.0, 0.0, math.pi / 2), (-2.0, 0.0), e)       # facing +y, goal at -x: to the left
    assert math.isclose(o[0], 2.0) and math.isclose(o[1], math.pi / 2)
    o = waypoint_observation((0.0, 0.0, 3.0), (-1.0, -0.1), e)              # just across the +-pi seam: wrapped
    assert -math.pi < o[1] <= math.pi and abs(o[1]) < 0.3
    assert np.array_equal(waypoint_observation(None, (1.0, 1.0), e)[:2], [0.0, 0.0])
