"""Gather the inputs of one control tick by their stamps (ROS-free).

A node that must act on a consistent set of inputs (joint states, contacts, state estimate,
action, all stamped with the same sim time) feeds every message in with :meth:`TickGate.put`
and asks :meth:`TickGate.ready` for the newest tick at which every required input is present.
Optional inputs are handed out as their latest value, whatever its stamp.
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

import numpy as np

from rtl_common.geometry import quat_to_matrix

STAMP_TOLERANCE_S = 1e-4


class TickGate:
    """Latest message and stamp per input name; a tick is ready when all required stamps match."""

    def __init__(self, required: Iterable[str], optional: Iterable[str] = ()) -> None:
        self.required = tuple(required)
        self.optional = tuple(optional)
        self._latest: dict[str, tuple[float, Any]] = {}
        self.last_tick = -float("inf")

    def put(self, name: str, stamp: float, msg: Any) -> None:
        if name not in self.required and name not in self.optional:
            raise KeyError(f"unknown input '{name}'")
        self._latest[name] = (stamp, msg)

    def latest(self, name: str) -> tuple[float, Any] | None:
        return self._latest.get(name)

    def ready(self) -> float | None:
        """The stamp of a complete, not yet consumed tick, or None."""
        if any(n not in self._latest for n in self.required):
            return None
        stamps = [self._latest[n][0] for n in self.required]
        t = stamps[0]
        if all(abs(s - t) <= STAMP_TOLERANCE_S for s in stamps) and t > self.last_tick + STAMP_TOLERANCE_S:
            return t
        return None

    def take(self, t: float) -> dict[str, Any]:
        """Consume tick ``t``: every required message and the latest optional ones (or None)."""
        self.last_tick = t
        out = {n: self._latest[n][1] for n in self.required}
        out.update({n: self._latest[n][1] if n in self._latest else None for n in self.optional})
        return out

    def age(self, name: str, now: float) -> float:
        """Sim seconds since the latest ``name`` message (inf if none)."""
        entry = self._latest.get(name)
        return float("inf") if entry is None else now - entry[0]


def stamp_parts(t: float) -> tuple[int, int]:
    """``t`` (s) as a ROS stamp's ``(sec, nanosec)``, rounded to the nanosecond."""
    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return sec, nanosec


def wire_velocity(quat_wxyz: Sequence[float], v_world: Sequence[float]) -> np.ndarray:
    """``v_world`` (m/s, world frame) as a node reads it back from ``/state/odom``: the twist goes out in
    the body frame (``ros_convert.odometry``) and is rotated back to the world on reading
    (``ros_convert.odom_arrays``), with that round trip's rounding (about 1e-16 m/s). The fast loop hands
    its leg controller this velocity, so that it sees the numbers the leg controller node sees."""
    rot = quat_to_matrix(quat_wxyz)
    return rot @ (rot.T @ np.asarray(v_world, dtype=float))


def wire_time(t: float) -> float:
    """``t`` (s) as a node reads it back from a message stamp (``ros_convert.stamp_of`` then
    ``seconds_of``), without ROS. The fast loop uses it so that its components see the very
    times the nodes see."""
    sec, nanosec = stamp_parts(t)
    return sec + nanosec * 1e-9
