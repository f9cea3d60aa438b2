"""The fast loop's stand-ins for the wire (`rtl_common.sync`) give the very numbers a node reads back."""
from __future__ import annotations

import numpy as np

from rtl_common.ros_convert import odom_arrays, odometry, seconds_of, stamp_of
from rtl_common.sync import wire_time, wire_velocity


def test_wire_velocity_is_the_odometry_round_trip_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    moved = 0
    for _ in range(500):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        v_world = rng.normal(0.0, 0.5, 3)
        _, _, v_read, _ = odom_arrays(odometry(1.23, rng.normal(size=3), quat, v_world, rng.normal(size=3)))
        assert np.array_equal(wire_velocity(quat, v_world), v_read)
        moved += not np.array_equal(v_read, v_world)
    assert moved > 100, "the round trip rounds: without wire_velocity the fast loop would see other numbers"


def test_wire_time_is_the_stamp_round_trip_to_the_bit() -> None:
    for k in range(0, 200_000, 7):
        t = k * 0.002
        assert wire_time(t) == seconds_of(stamp_of(t))
