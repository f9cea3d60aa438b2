"""Periodic trot with contact-state correction (ROS-free).

Schedule: leg i has phase ``phi_i = frac((t - t0) f + offset_i)`` (t0 = first update); it is
scheduled in stance for ``phi_i < duty`` and in swing otherwise. Defaults (REFERENCE §5):
f = 2 Hz, offsets FR, FL, RR, RL = 0, .5, .5, 0, duty 0.5 (diagonal pairs; FR and RL start in
stance, FL and RR start in swing).

Contact-state correction (the rule), per leg and per control tick, from the measured contacts:

- SWING: scheduled swing, no early touchdown yet. The foot follows the swing trajectory and
  carries no force in the stance QP.
- EARLY: scheduled swing, and the foot has reported contact at a swing progress
  >= ``early_touchdown_progress`` (default 0.55): the swing ends there; the leg is a loaded
  stance leg for the rest of its scheduled swing and on into its scheduled stance. Contacts
  earlier in the swing (scuffing right after lift-off) are ignored.
- STANCE: scheduled stance and the foot is, or has been during this stance, in contact (or it
  touched down early): loaded in the QP until its scheduled lift-off. Losing contact in
  mid-stance does not unload it (contact flicker must not make the forces jump).
- LATE: scheduled stance but the foot has not touched down yet (with ``late_touchdown``): it is
  not loaded in the QP and keeps reaching down below its planned foothold (swing.py) until it
  reports contact, then becomes STANCE. After ``late_max_fraction`` of the stance without contact
  it is loaded anyway (STANCE), so a missed contact sensor cannot keep a leg idle forever.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtl_locomotion.locomotion_config import GaitConfig

SWING, EARLY, STANCE, LATE = "swing", "early", "stance", "late"
N_LEGS = 4


@dataclass
class GaitState:
    """One tick of the gait, per leg (FR, FL, RR, RL)."""

    phase: np.ndarray            # (4,) cycle phase in [0, 1)
    scheduled_stance: np.ndarray  # (4,) bool
    mode: tuple[str, ...]        # SWING | EARLY | STANCE | LATE
    loaded: np.ndarray           # (4,) bool: carries force in the stance QP (STANCE or EARLY)
    swing_progress: np.ndarray   # (4,) in [0, 1] during a scheduled swing, 1 otherwise
    stance_progress: np.ndarray  # (4,) in [0, 1] during a scheduled stance, 0 otherwise
    lift_off: np.ndarray         # (4,) bool: the scheduled swing began since the last tick
    late_time: np.ndarray        # (4,) s since the scheduled touchdown for LATE legs, else 0


class TrotGait:
    """Trot schedule plus the contact-state machine described in the module docstring."""

    def __init__(self, cfg: GaitConfig) -> None:
        self.cfg = cfg
        self.offsets = np.asarray(cfg.phase_offsets, dtype=float)
        self.reset()

    @property
    def period(self) -> float:
        return 1.0 / self.cfg.frequency

    @property
    def stance_duration(self) -> float:
        return self.cfg.duty / self.cfg.frequency

    @property
    def swing_duration(self) -> float:
        return (1.0 - self.cfg.duty) / self.cfg.frequency

    def reset(self) -> None:
        self.t0: float | None = None
        self._prev_sched: np.ndarray | None = None
        self._prev_cycle = np.zeros(N_LEGS, dtype=int)
        self._touched = np.zeros(N_LEGS, dtype=bool)   # early touchdown in the current swing
        self._seen = np.zeros(N_LEGS, dtype=bool)      # contact seen in the current stance

    def phases(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(phase (4,), cycle index (4,)) at time t."""
        t0 = t if self.t0 is None else self.t0
        x = (t - t0) * self.cfg.frequency + self.offsets
        cycle = np.floor(x)
        return x - cycle, cycle.astype(int)

    def update(self, t: float, contacts: np.ndarray) -> GaitState:
        """Advance to time t (s) with measured foot contacts (4 bool)."""
        cfg = self.cfg
        if self.t0 is None:
            self.t0 = t
        contacts = np.asarray(contacts, dtype=bool)
        phase, cycle = self.phases(t)
        sched = phase < cfg.duty
        first = self._prev_sched is None
        prev = np.zeros(N_LEGS, dtype=bool) if first else self._prev_sched
        # a new scheduled period started (also catches a whole period skipped between ticks)
        new_period = (sched != prev) | (cycle != self._prev_cycle)
        lift_off = ~sched & (new_period | first)
        begin_stance = sched & (new_period | first)
        self._touched[lift_off] = False
        self._seen[begin_stance] = self._touched[begin_stance]
        swing_prog = np.where(sched, 1.0, (phase - cfg.duty) / (1.0 - cfg.duty))
        stance_prog = np.where(sched, phase / cfg.duty, 0.0)
        late_time = np.zeros(N_LEGS)
        modes: list[str] = []
        for i in range(N_LEGS):
            if not sched[i]:
                if not self._touched[i] and contacts[i] and swing_prog[i] >= cfg.early_touchdown_progress:
                    self._touched[i] = True
                modes.append(EARLY if self._touched[i] else SWING)
                continue
            if contacts[i]:
                self._seen[i] = True
            if self._seen[i] or not cfg.late_touchdown or stance_prog[i] >= cfg.late_max_fraction:
                self._seen[i] = True
                modes.append(STANCE)
            else:
                modes.append(LATE)
                late_time[i] = stance_prog[i] * self.stance_duration
        self._prev_sched = sched.copy()
        self._prev_cycle = cycle.copy()
        loaded = np.array([m in (STANCE, EARLY) for m in modes])
        return GaitState(phase=phase, scheduled_stance=sched, mode=tuple(modes), loaded=loaded,
                         swing_progress=swing_prog, stance_progress=stance_prog, lift_off=lift_off,
                         late_time=late_time)
