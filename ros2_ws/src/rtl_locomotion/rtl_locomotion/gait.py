"""Periodic trot with contact-state correction (ROS-free).

Schedule: leg i has phase ``phi_i = frac((t - t0) f + offset_i)`` (t0 = first update); it is
scheduled in stance for ``phi_i < duty`` and in swing otherwise. Defaults (REFERENCE §5):
f = 2 Hz, offsets FR, FL, RR, RL = 0, .5, .5, 0, duty 0.5 (diagonal pairs; FR and RL start in
stance, FL and RR start in swing).

Contact-state correction (the rule), per leg and per control tick, from the measured contacts:

- HOLD (delayed lift-off): scheduled swing, but fewer than ``liftoff_min_support`` other feet
  are on the ground as stance feet (the other pair is late): the foot stays a loaded stance foot,
  for at most ``liftoff_max_delay`` of the swing; the swing then runs in the time left (progress
  re-scaled to [0, 1]). This keeps the trot from dropping to one or no supporting foot.
- SWING: scheduled swing, no early touchdown yet. The foot follows the swing trajectory and
  carries no force in the stance QP.
- EARLY: scheduled swing, and the foot has reported contact at a swing progress
  >= ``early_touchdown_progress`` (default 0.55): the swing ends there and the leg is a stance
  leg for the rest of its scheduled swing and on into its scheduled stance. Contacts earlier in
  the swing (scuffing right after lift-off) are ignored.
- STANCE: scheduled stance and the foot reports contact now: loaded in the QP.
- LATE (late touchdown): scheduled stance, but the foot has not touched down yet in this stance:
  NOT loaded in the QP; it keeps reaching down from its planned foothold at
  ``late_reach_speed`` (swing.py) until it reports contact, then it is STANCE.
- LOST: scheduled stance (or EARLY), the foot had contact in this stance but reports none now
  (a bounce after touchdown, a slip, a hole): it stays loaded (unloading on every contact
  flicker makes the support chatter and the body sag), but its joints also get the swing PD
  towards its last contact point, reaching down from there at ``late_reach_speed``, so a
  force-controlled foot in the air cannot fly off.

``late_time`` counts, for LATE and LOST legs, from the moment the contact was due or lost.
With ``late_touchdown: false`` scheduled stance legs are loaded whatever the contacts say
(pure schedule, no PD).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtl_locomotion.locomotion_config import GaitConfig

SWING, EARLY, STANCE, LATE, LOST, HOLD = "swing", "early", "stance", "late", "lost", "hold"
LOADED = (STANCE, EARLY, LOST, HOLD)
N_LEGS = 4


@dataclass
class GaitState:
    """One tick of the gait, per leg (FR, FL, RR, RL)."""

    phase: np.ndarray            # (4,) cycle phase in [0, 1)
    scheduled_stance: np.ndarray  # (4,) bool
    mode: tuple[str, ...]        # SWING | EARLY | STANCE | LATE | LOST | HOLD
    loaded: np.ndarray           # (4,) bool: carries force in the stance QP (STANCE, EARLY, LOST, HOLD)
    swing_progress: np.ndarray   # (4,) in [0, 1] during the (possibly delayed) swing, 1 otherwise
    swing_time: np.ndarray       # (4,) duration of that swing (s): shortened by a delayed lift-off
    stance_progress: np.ndarray  # (4,) in [0, 1] during a scheduled stance, 0 otherwise
    lift_off: np.ndarray         # (4,) bool: the swing began at this tick
    late_time: np.ndarray        # (4,) s since the contact was due or lost, LATE legs; else 0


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
        self._miss_since = np.full(N_LEGS, np.nan)     # when a due contact went missing (s)
        self._swing_start = np.full(N_LEGS, np.nan)    # scheduled-swing fraction at actual lift-off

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
        begin_swing = ~sched & (new_period | first)
        begin_stance = sched & (new_period | first)
        self._touched[begin_swing] = False
        self._swing_start[begin_swing] = np.nan
        self._seen[begin_stance] = self._touched[begin_stance]
        self._seen |= sched & contacts
        raw_swing = np.where(sched, 1.0, (phase - cfg.duty) / (1.0 - cfg.duty))
        stance_prog = np.where(sched, phase / cfg.duty, 0.0)
        supporting = contacts & (sched | self._touched)
        swing_prog = np.ones(N_LEGS)
        swing_time = np.full(N_LEGS, self.swing_duration)
        lift_off = np.zeros(N_LEGS, dtype=bool)
        late_time = np.zeros(N_LEGS)
        modes: list[str] = []
        for i in range(N_LEGS):
            if not sched[i] and not self._touched[i]:
                if np.isnan(self._swing_start[i]):
                    others = int(supporting.sum()) - int(supporting[i])
                    if (contacts[i] and others < cfg.liftoff_min_support
                            and raw_swing[i] < cfg.liftoff_max_delay):
                        modes.append(HOLD)
                        self._miss_since[i] = np.nan
                        continue
                    self._swing_start[i] = raw_swing[i]
                    lift_off[i] = True
                s0 = self._swing_start[i]
                swing_prog[i] = (raw_swing[i] - s0) / (1.0 - s0)
                swing_time[i] = (1.0 - s0) * self.swing_duration
                if contacts[i] and swing_prog[i] >= cfg.early_touchdown_progress:
                    self._touched[i] = True
                else:
                    modes.append(SWING)
                    self._miss_since[i] = np.nan
                    continue
            if contacts[i] or not cfg.late_touchdown:
                modes.append(STANCE if sched[i] else EARLY)
                self._miss_since[i] = np.nan
                continue
            had_contact = bool(self._seen[i] or self._touched[i])
            if np.isnan(self._miss_since[i]):
                # due at the scheduled touchdown if it never touched, else now (contact lost)
                self._miss_since[i] = t if had_contact else t - stance_prog[i] * self.stance_duration
            modes.append(LOST if had_contact else LATE)
            late_time[i] = t - self._miss_since[i]
        self._prev_sched = sched.copy()
        self._prev_cycle = cycle.copy()
        loaded = np.array([m in LOADED for m in modes])
        return GaitState(phase=phase, scheduled_stance=sched, mode=tuple(modes), loaded=loaded,
                         swing_progress=swing_prog, swing_time=swing_time, stance_progress=stance_prog,
                         lift_off=lift_off, late_time=late_time)
