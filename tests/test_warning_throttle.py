"""The nodes' rate-limited warnings (rtl_common.throttle): once per period per kind, kinds independent."""
from __future__ import annotations

import pytest

from rtl_common.throttle import WarningThrottle


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_one_warning_per_period_per_kind() -> None:
    out: list[str] = []
    clock = FakeClock()
    warn = WarningThrottle(out.append, period_s=1.0, clock=clock)
    assert warn("cloud 1", "cloud") and warn("imu 1", "imu")        # a flood of one kind hides no other
    clock.t += 0.5
    assert not warn("cloud 2", "cloud") and not warn("cloud 3", "cloud")
    assert warn.suppressed["cloud"] == 2
    clock.t += 0.5                                                   # a full period after the first
    assert warn("cloud 4", "cloud")
    assert warn.suppressed["cloud"] == 0
    assert out == ["cloud 1", "imu 1", "cloud 4"]


def test_now_too_goes_out_inside_the_period() -> None:
    out: list[str] = []
    clock = FakeClock()
    warn = WarningThrottle(out.append, clock=clock)
    warn("first stall", "action")
    clock.t += 0.1
    assert warn("a new stall", "action", now_too=True)
    clock.t += 0.1
    assert not warn("still stalled", "action")                       # the period restarts at the forced one
    assert out == ["first stall", "a new stall"]


def test_a_bad_period_is_refused() -> None:
    with pytest.raises(ValueError, match="period_s"):
        WarningThrottle(print, period_s=float("nan"))
