"""Scripted stand-ins for the HP-Student (tests, fault injection, the fast loop), ROS-free.

Kinds (``action(tick, t)`` gives the action of one tick, ``None`` for "nothing published"):

* ``random``: uniform in the action set A (seeded);
* ``max_vx``: a_v,x at its limit (+10 m/s^2), everything else 0: pushes vx out of S;
* ``zero``: all zeros; ``nan``: NaN; ``outside``: beyond A (|a_v,x| = 50);
* ``silent_after``: zeros until ``fault_after_s`` of sim time, then nothing (a hang);
* ``slow``: an action only every ``every_n`` ticks (the wrong rate).

``fault_after_s`` delays the fault for every kind: before it the student sends zeros.
"""
from __future__ import annotations

import numpy as np

KINDS = ("random", "max_vx", "zero", "nan", "outside", "silent_after", "slow")
A_MAX = np.array([10.0, 10.0, 10.0, 20.0, 20.0, 20.0])   # the action set A of REFERENCE §1 (m/s^2, rad/s^2)


class ScriptedStudent:
    """One scripted student; deterministic for a given seed and call sequence."""

    def __init__(self, kind: str = "random", seed: int = 0, fault_after_s: float = 0.0, every_n: int = 5) -> None:
        if kind not in KINDS:
            raise ValueError(f"scripted student kind must be one of {list(KINDS)} (got {kind!r})")
        self.kind = kind
        self.after = float(fault_after_s)
        self.every_n = max(1, int(every_n))
        self.rng = np.random.default_rng(int(seed))
        self.ticks = 0

    def _faulty_action(self) -> np.ndarray:
        if self.kind == "random":
            return self.rng.uniform(-A_MAX, A_MAX)
        if self.kind == "max_vx":
            return np.array([10.0, 0, 0, 0, 0, 0])
        if self.kind == "nan":
            return np.full(6, np.nan)
        if self.kind == "outside":
            return np.array([50.0, 0, 0, 0, 0, 0])
        return np.zeros(6)

    def action(self, t: float) -> np.ndarray | None:
        """The action for the tick at sim time ``t`` (s), or None when nothing is sent."""
        self.ticks += 1
        faulty = t >= self.after
        if faulty and self.kind == "silent_after":
            return None
        if faulty and self.kind == "slow" and self.ticks % self.every_n:
            return None
        return self._faulty_action() if faulty else np.zeros(6)
